// Fused MSPP light pass (ALGORITHMS.md §7): one fragment per light texel walks the light ray
// through the group's planes and writes the transmittance before each slice, T_0..T_{n-1},
// one layer of a texture array per slice, and folds the group into the attenuation A in place.
//! requires: A_FORMAT BLUR VOLUME_OUT
// VOLUME_OUT 1 (the light volume's build, mspp/lightvolume.py): T_j goes into layer first + j of
// the 3-D light volume instead of layer j of the group's array.
// BLUR 1 (translucency): the group starts from the blurred attenuation, read from u_T, and
// writes A into the other buffer (bound as u_A); 0: A is read and written in place.

#include "fused_common.glsl"
#if BLUR == 1
#include "disk.glsl"
#endif

// Frame block: u_inv_light_vp, u_light_size, u_ert (early termination: stop attenuating once
// trans <= 1 - u_ert).
layout(A_FORMAT, binding = IMAGE_A) uniform image2D u_A;  // read and written by this texel only
#if VOLUME_OUT == 1
layout(A_FORMAT, binding = IMAGE_LIGHT_VOLUME) uniform writeonly image3D u_light_volume_img;
#define STORE_T(j, t) imageStore(u_light_volume_img, ivec3(texel, first + (j)), vec4(t))
#else
// layer j: T_j, the transmittance before group slice j
layout(A_FORMAT, binding = IMAGE_LAYERS) uniform writeonly image2DArray u_T_layers;
#define STORE_T(j, t) imageStore(u_T_layers, ivec3(texel, j), vec4(t))
#endif

flat in int v_group;

void main() {
    int first = group_first(v_group), count = group_count(v_group);
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec2 ndc = gl_FragCoord.xy / float(u_light_size) * 2.0 - 1.0;
    vec4 o = u_inv_light_vp * vec4(ndc, -1.0, 1.0);
    vec3 origin = o.xyz / o.w;
    vec3 dir = u_wl;
    if (u_point_light == 1) {  // the ray from the light through this texel
        dir = normalize(origin - u_light_pos);
        origin = u_light_pos;
    }
    float exponent = light_exponent_at(origin + dir);
#if BLUR == 1
    float trans = disk(gl_FragCoord.xy, blur_radius(v_group));
#else
    float trans = imageLoad(u_A, texel).r;
#endif
    // Each pass of the outer loop walks on to the ray's next sample that may be occupied,
    // storing T_j on the way (cheap; one occupancy lookup answers for `stride` planes), then
    // attenuates by that sample: lanes that meet empty space or leave the box skip ahead
    // independently instead of idling through masked samples. Once the light is spent
    // (trans <= 1 - u_ert) the group attenuates it no further: the walk stops and the rest of
    // T_j is stored.
    vec3 dtex = plane_step(dir);
    int stride = occupancy_stride(dtex);
    int j = 0, checked = 0;  // the next plane that needs a lookup
    bool occ = false;
    while (j < count && trans > 1.0 - u_ert) {
        vec3 tex, world, seg, span;
        float u0, u1;
        bool hit = false;
        for (; j < count; ++j) {
            STORE_T(j, trans);
            if (!plane_slab(origin, dir, first + j, dtex, first + j == 0, tex, world, seg, span,
                            u0, u1))
                continue;
            if (j >= checked) {
                occ = occupied_near(tex);
                checked = j + stride;
            }
            if (occ) {
                hit = true;
                break;
            }
        }
        if (!hit) break;
        float e = exponent * (u1 - u0) * length(span) / length(dtex);
        trans *= 1.0 - classify_slab(tex, seg + u0 * span, seg + u1 * span, e).a;
        ++j;
    }
    for (; j < count; ++j) STORE_T(j, trans);
    imageStore(u_A, texel, vec4(trans));
}
