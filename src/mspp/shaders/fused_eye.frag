// Fused MSPP eye pass (ALGORITHMS.md §7): one fragment per pixel walks the eye ray through the
// group's planes, shades each sample with its slice's T_j, composites the slab in registers and
// folds it into the eye buffer once (image load/store: one fragment per pixel per pass).
//! requires: SHADOW FTB ERT EYE_FORMAT GEOMETRY
// GEOMETRY 1: the walk stops at the opaque surfaces' depth (samples at or behind it are hidden).
// SHADOW 0: T = 1; 1: the group's layers T_j; SHADOW_VOLUME: the light volume built before the
// frame (light_volume.glsl), at each sample. FTB 1: front-to-back "under" (early ray
// termination possible), 0: "over".

#include "fused_common.glsl"
#include "shade.glsl"
#include "occluders.glsl"

// Frame block: u_inv_eye_vp, u_eye_vp, u_light_vp, u_size, u_eye_exponent, u_ert (early ray
// termination threshold on the eye opacity).
#if SHADOW == 1
// layer j: T_j, the transmittance before group slice j
layout(binding = BINDING_LAYERS) uniform sampler2DArray u_layers;
#elif SHADOW == SHADOW_VOLUME
#include "light_volume_sample.glsl"
#endif
layout(EYE_FORMAT, binding = IMAGE_EYE) uniform image2D u_eye_img;
#if GEOMETRY == 1
layout(binding = BINDING_DEPTH) uniform sampler2D u_depth;
#endif

flat in int v_group;

void main() {
    int first = group_first(v_group), count = group_count(v_group);
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 dst = imageLoad(u_eye_img, pixel);
#if FTB == 1 && ERT == 1
    if (dst.a >= u_ert) return;
#endif
    vec2 ndc = gl_FragCoord.xy / u_size * 2.0 - 1.0;
    vec4 p0 = u_inv_eye_vp * vec4(ndc, -1.0, 1.0);
    vec4 p1 = u_inv_eye_vp * vec4(ndc, 1.0, 1.0);
    vec3 origin = p0.xyz / p0.w;
    vec3 dir = p1.xyz / p1.w - origin;
    vec3 C = vec3(0.0);
    float A = 0.0;
#if GEOMETRY == 1
    float surface = texelFetch(u_depth, pixel, 0).r;
#endif
    // Each pass of the outer loop walks on to the ray's next sample in the box, in front of the
    // surfaces and possibly occupied (cheap tests only; one occupancy lookup answers for
    // `stride` planes), then samples and composites it: lanes skip empty space independently
    // instead of idling through masked samples.
    vec3 dtex = plane_step(dir);
    int stride = occupancy_stride(dtex);
    int j = 0, checked = 0;  // the next plane that needs a lookup
    bool occ = false;
    while (true) {
        vec3 tex, world, seg, span;
        float u0, u1;
        bool hit = false;
        for (; j < count; ++j) {
            if (!plane_slab(origin, dir, first + j, dtex, first + j == 0, tex, world, seg, span,
                            u0, u1))
                continue;
#if GEOMETRY == 1
            vec4 e = u_eye_vp * vec4(world, 1.0);
            if (e.z / e.w * 0.5 + 0.5 >= surface) {  // the depth test the slices get
#if FTB == 1
                j = count;  // every later sample is further away
                break;
#else
                continue;
#endif
            }
#endif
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
        int slice = j++;
        vec3 front = seg + u0 * span;
        float e = u_eye_exponent * (u1 - u0) * length(span) / length(dtex);
        float centre;
        vec4 c = classify_slab(tex, front, seg + u1 * span, e, SHADOW != SHADOW_VOLUME, centre);
        float a = c.a;
        if (a <= 0.0) continue;
        float T = 1.0;
#if SHADOW != 0
        // the light that crossed this plane, on the light ray through the slab's extinction
        vec3 lit = (seg + (u0 + centre * (u1 - u0)) * span - 0.5) * u_extent;
#if SHADOW == SHADOW_VOLUME
        T = light_volume_sample(lit, plane_offset(first + slice), a);
#else
        vec4 l = u_light_vp * vec4(lit, 1.0);
        vec2 luv = l.xy / l.w * 0.5 + 0.5;
        T = textureLod(u_layers, vec3(luv, float(slice)), 0.0).r;
        T *= slab_self_shadow(a, light_exponent_at(lit) / u_eye_exponent);
#endif
        T *= occluder_visibility(lit, 1.5);
#endif
        vec3 col = shade(c.rgb, T, front, (front - 0.5) * u_extent) * a;
#if FTB == 1
        C += (1.0 - A) * col;
        A += (1.0 - A) * a;
#if ERT == 1
        if (dst.a + (1.0 - dst.a) * A >= u_ert) break;
#endif
#else
        C = col + (1.0 - a) * C;
        A = a + (1.0 - a) * A;
#endif
    }
    if (A <= 0.0) return;
#if FTB == 1
    dst += (1.0 - dst.a) * vec4(C, A);
#else
    dst = vec4(C, A) + (1.0 - A) * dst;
#endif
    imageStore(u_eye_img, pixel, dst);
}
