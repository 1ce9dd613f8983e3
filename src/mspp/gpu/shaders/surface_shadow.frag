// Surface pass: the volume's shadow on opaque surfaces. After the light buffers hold a group's
// slices, every geometry pixel whose surface point lies between the group's first plane and
// the next group's (along the slice normal) reads the transmittance that reaches it, as a
// volume sample there would, and stores it (the final light buffer would be wrong for
// surfaces inside the volume).
//! requires: MODE N_LIGHT
// MODE 1: half-angle, u_T holds T after the group's one slice (before it: 1 in the first group).
// MODE 2: MSPP, u_T holds A before the group, u_L[j] the group's light-step opacities:
//         T = A * prod_{j<i} (1 - L_j) with i the group planes before the point (as eye.frag).
// MODE 3: fused MSPP, u_layers the transmittance before each group slice, u_T A after it. The
//         fused light pass writes u_layers only over the group's slab inside the (occupied) box
//         (and a margin); the rest holds -1, cleared before the pass: there the group
//         attenuated nothing and the texel's T is A's.

#include "light.glsl"
#include "light_lookup.glsl"

uniform sampler2D u_depth;     // the geometry pass's depth
uniform mat4 u_inv_eye_vp;
uniform mat4 u_light_vp;
uniform vec2 u_size;
uniform float u_d_lo;          // the band (u_d_lo, u_d_hi] of plane offsets this pass serves
uniform float u_d_hi;
uniform int u_lo_open;         // 1: no lower bound (the first group)
uniform int u_hi_open;         // 1: no upper bound (the last group)
uniform float u_planes[64];    // the group's plane offsets, j < u_count (the same float32
uniform int u_count;           // values as the bands' bounds, so bands and counts agree)
uniform sampler2D u_T;
#if MODE == 2
uniform sampler2D u_L[N_LIGHT];
#elif MODE == 3
uniform sampler2DArray u_layers;
#endif

out vec4 frag;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float z = texelFetch(u_depth, pixel, 0).r;
    if (z >= 1.0) discard;  // no surface here
    vec2 ndc = gl_FragCoord.xy / u_size * 2.0 - 1.0;
    vec4 w = u_inv_eye_vp * vec4(ndc, z * 2.0 - 1.0, 1.0);
    vec3 world = w.xyz / w.w;
    float d = dot(u_h, world);
    if ((u_lo_open == 0 && d <= u_d_lo) || (u_hi_open == 0 && d > u_d_hi)) discard;
    int i = 0;  // group planes nearer the light than the point
    for (int j = 0; j < u_count; ++j) {
        if (u_planes[j] < d) i = j + 1;
    }
    float T = 1.0;
    vec4 c = u_light_vp * vec4(world, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    bool covered = c.w > 0.0 && all(greaterThanEqual(uv, vec2(0.0))) &&
                   all(lessThanEqual(uv, vec2(1.0)));
    if (covered) {  // outside the light buffer nothing of the volume is in the way
#if MODE == 1
        if (i > 0) T = bilinear(textureGather(u_T, uv), bilinear_weights(u_T, uv));
#elif MODE == 2
        vec4 g = textureGather(u_T, uv);
        for (int j = 0; j < N_LIGHT; ++j) {
            if (j < i) g *= vec4(1.0) - textureGather(u_L[j], uv);
        }
        T = bilinear(g, bilinear_weights(u_T, uv));
#else
        vec4 a = textureGather(u_T, uv);
        vec4 t = i < u_count ? textureGather(u_layers, vec3(uv, float(i))) : a;
        t = mix(a, t, step(vec4(0.0), t));  // texels the group's pass did not write: A
        T = bilinear(t, bilinear_weights(u_T, uv));
#endif
    }
    frag = vec4(T);
}
