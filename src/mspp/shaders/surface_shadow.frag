// Surface pass: the volume's shadow on opaque surfaces. After the light buffers hold a group's
// slices, every geometry pixel whose surface point lies between the group's first plane and
// the next group's (along the slice normal) reads the transmittance that reaches it, as a
// volume sample there would, and stores it (the final light buffer would be wrong for
// surfaces inside the volume).
//! requires: MODE N_LIGHT
// MODE SURFACE_SINGLE: half-angle, u_T holds T after the group's one slice (before it: 1 in
//         the first group).
// MODE SURFACE_MULTI: MSPP, u_T holds A before the group, u_L[j] the group's light-step
//         opacities: T = A * prod_{j<i} (1 - L_j) with i the group planes before the point
//         (as eye.frag).
// MODE SURFACE_FUSED: fused MSPP, u_layers the transmittance before each group slice, u_T A
//         after it. The fused light pass writes u_layers only over the group's slab inside the
//         (occupied) box (and a margin); the rest holds -1, cleared before the pass: there the
//         group attenuated nothing and the texel's T is A's.
// MODE SURFACE_VOLUME: the light volume (light_volume.glsl) at the surface point, every surface
//         pixel in one pass (group 0).
// The group (v_group, from the cover's vertices) serves the surface points whose offset along
// u_h lies in (d[first], d[first + count]], open below for the first group and above for the
// last; its planes and that band come from the same plane_offset(), so they agree.
// Frame block: u_inv_eye_vp, u_light_vp, u_size.

#include "light.glsl"
#include "light_lookup.glsl"
#include "groups.glsl"

layout(binding = BINDING_DEPTH) uniform sampler2D u_depth;  // the geometry pass's depth
#if MODE == SURFACE_VOLUME
#include "light_volume.glsl"
#else
layout(binding = BINDING_T) uniform sampler2D u_T;
#endif
#if MODE == SURFACE_MULTI
layout(binding = BINDING_L0) uniform sampler2D u_L[N_LIGHT];
#elif MODE == SURFACE_FUSED
layout(binding = BINDING_LAYERS) uniform sampler2DArray u_layers;
#endif

flat in int v_group;
out vec4 frag;

void main() {
    int first = group_first(v_group), count = group_count(v_group);
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float z = texelFetch(u_depth, pixel, 0).r;
    if (z >= 1.0) discard;  // no surface here
    vec2 ndc = gl_FragCoord.xy / u_size * 2.0 - 1.0;
    vec4 w = u_inv_eye_vp * vec4(ndc, z * 2.0 - 1.0, 1.0);
    vec3 world = w.xyz / w.w;
#if MODE == SURFACE_VOLUME
    frag = vec4(light_volume_T(world));
#else
    float d = dot(u_h, world);
    bool lo_open = first == 0, hi_open = first + count >= u_slice_count;
    if ((!lo_open && d <= plane_offset(first)) || (!hi_open && d > plane_offset(first + count)))
        discard;
    int i = 0;  // group planes nearer the light than the point
    for (int j = 0; j < count; ++j) {
        if (plane_offset(first + j) < d) i = j + 1;
    }
    float T = 1.0;
    vec4 c = u_light_vp * vec4(world, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    bool covered = c.w > 0.0 && all(greaterThanEqual(uv, vec2(0.0))) &&
                   all(lessThanEqual(uv, vec2(1.0)));
    if (covered) {  // outside the light buffer nothing of the volume is in the way
#if MODE == SURFACE_SINGLE
        if (i > 0) T = bilinear(textureGather(u_T, uv), bilinear_weights(u_T, uv));
#elif MODE == SURFACE_MULTI
        vec4 g = textureGather(u_T, uv);
        for (int j = 0; j < N_LIGHT; ++j) {
            if (j < i) g *= vec4(1.0) - textureGather(u_L[j], uv);
        }
        T = bilinear(g, bilinear_weights(u_T, uv));
#else
        vec4 a = textureGather(u_T, uv);
        vec4 t = i < count ? textureGather(u_layers, vec3(uv, float(i))) : a;
        t = mix(a, t, step(vec4(0.0), t));  // texels the group's pass did not write: A
        T = bilinear(t, bilinear_weights(u_T, uv));
#endif
    }
    frag = vec4(T);
#endif
}
