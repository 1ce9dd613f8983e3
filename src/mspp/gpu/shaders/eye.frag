// Eye pass: shade slice fragments per ALGORITHMS.md §2 and emit premultiplied colour for the
// blend state the pass sets ("under" or "over"), or the scalar for maximum intensity projection.
//! requires: SHADOW N_LIGHT COMPOSITE
// SHADOW 0: no shadow (T = 1); 1: one light buffer T (half-angle, §4);
//        2: attenuation A and N_LIGHT per-slice light buffers L_j of the group (MSPP, §5).
// COMPOSITE 0: emission-absorption; 1: maximum intensity projection.
// Opaque surfaces hide the slices behind them by the depth test (the pass binds their depth);
// with OCCLUDERS 1 a sample behind a mesh or the ground from the light gets T = 0.

#include "common.glsl"
#include "light_lookup.glsl"
#include "shade.glsl"
#include "occluders.glsl"

in vec3 v_tex;
in vec3 v_world;
in vec3 v_light_clip;
flat in int v_slice;

uniform float u_eye_exponent;   // eye step / reference step
uniform sampler2D u_T;          // SHADOW 1: T; SHADOW 2: A
#if SHADOW == 2
uniform sampler2D u_L[N_LIGHT];
uniform int u_group_first;      // slice number of the group's first slice
#endif

out vec4 frag;

void main() {
#if COMPOSITE == 1
    vec2 sv = sample_sv(v_tex);
    float s = sv.x * sv.y;  // masked data counts as s = 0
    frag = vec4(s, s, s, 1.0);
#else
    vec4 c = classify(v_tex);
    float a = correct_opacity(c.a, u_eye_exponent);
    if (a <= 0.0) discard;  // blend-neutral: skip the shadow reads
    float T = 1.0;
#if SHADOW > 0
    vec2 luv = light_uv(v_light_clip);
#endif
#if SHADOW == 1
    T = bilinear(textureGather(u_T, luv), bilinear_weights(u_T, luv));
#elif SHADOW == 2
    int i = v_slice - u_group_first;
    vec4 g = textureGather(u_T, luv);
    for (int j = 0; j < N_LIGHT; ++j) {
        if (j < i) g *= vec4(1.0) - textureGather(u_L[j], luv);
    }
    T = bilinear(g, bilinear_weights(u_T, luv));
#endif
#if SHADOW > 0
    T *= occluder_visibility(v_world, 1.5);
#endif
    vec3 col = shade(c.rgb, T, v_tex, v_world);
    frag = vec4(col * a, a);
#endif
}
