// Eye pass: shade slice fragments per ALGORITHMS.md §2 and emit premultiplied colour for the
// blend state the pass sets ("under" or "over"), or the scalar for maximum intensity projection.
//! requires: SHADOW N_LIGHT COMPOSITE CLIP
// CLIP 1: the polygons were cut from a slightly grown box (SliceStack.margin): fragments
// outside the box are discarded, so a pixel's samples do not depend on the rasteriser's rounding.
// SHADOW_NONE: T = 1; SHADOW_SINGLE: one light buffer T (half-angle, §4);
// SHADOW_MULTI: attenuation A and the N_LIGHT per-slice light buffers L_j of the group (MSPP,
//               §5); groups start at multiples of N_LIGHT, so slice k is slot k % N_LIGHT.
// SHADOW_VOLUME: the light volume (light_volume.glsl), built before the frame, at the sample.
// COMPOSITE_EA: emission-absorption; COMPOSITE_MIP: maximum intensity projection.
// Opaque surfaces hide the slices behind them by the depth test (the pass binds their depth);
// with OCCLUDERS a sample behind a mesh or the ground from the light gets T = 0.

#include "common.glsl"
#include "light_lookup.glsl"
#include "shade.glsl"
#include "occluders.glsl"
#include "clip.glsl"

in vec3 v_tex;
in vec3 v_world;
in vec3 v_light_clip;
flat in int v_slice;

#if SHADOW == SHADOW_SINGLE || SHADOW == SHADOW_MULTI
layout(binding = BINDING_T) uniform sampler2D u_T;  // SHADOW_SINGLE: T; SHADOW_MULTI: A
#endif
#if SHADOW == SHADOW_MULTI
layout(binding = BINDING_L0) uniform sampler2D u_L[N_LIGHT];
#endif
#if SHADOW == SHADOW_VOLUME
#include "light_volume_sample.glsl"
#endif

out vec4 frag;

void main() {
#if COMPOSITE == COMPOSITE_MIP
#if CLIP == 1
    if (!inside_box(v_tex)) discard;
#endif
    if (clipped(v_world)) discard;  // cut away: not seen
    vec2 sv = sample_sv(v_tex);
    float s = sv.x * sv.y;  // masked data counts as s = 0
    frag = vec4(s, s, s, 1.0);
#else
    if (!owned(v_tex)) discard;  // another rank's (sort-last, mspp.mpi)
#if PREINT == 1
    // the slab from this plane to the next along the eye ray (common.glsl, classify_slab), its
    // part inside what is kept (clip.glsl, kept_segment)
    vec3 step = plane_step(u_orthographic == 1 ? u_view_dir : v_world - u_eye_pos);
    vec3 origin = v_tex, span = step;
    float u0 = 0.0, u1 = 1.0;
    if (!sample_segment(v_tex, step, v_slice == 0, origin, span, u0, u1)) discard;
    vec3 front = origin + u0 * span, back = origin + u1 * span;
    float e = u_eye_exponent * (u1 - u0) * length(span) / length(step);
#else
    // point-sampled: the sample is the plane point, its step the stack's (no slab to find)
#if CLIP == 1
    if (!inside_box(v_tex)) discard;
#endif
    if (clipped(v_world)) discard;  // cut away: not seen
    vec3 front = v_tex, back = v_tex;
    float e = u_eye_exponent;
#endif
    float centre;
    vec4 c = classify_slab(v_tex, front, back, e, SHADOW != SHADOW_VOLUME, centre);
    float a = c.a;
    if (a <= 0.0) discard;  // blend-neutral: skip the shadow reads
    float T = 1.0;
#if SHADOW != SHADOW_NONE && PREINT == 1
    // the light that crossed this plane, on the light ray through the slab's extinction
    vec3 lit = (origin + (u0 + centre * (u1 - u0)) * span - 0.5) * u_extent;
#elif SHADOW != SHADOW_NONE
    vec3 lit = (v_tex - 0.5) * u_extent;  // the light at the sample
#endif
#if SHADOW == SHADOW_SINGLE || SHADOW == SHADOW_MULTI
    vec2 luv = light_uv((u_light_vp * vec4(lit, 1.0)).xyw);
#endif
#if SHADOW == SHADOW_VOLUME
    T = light_volume_sample(lit, dot(u_h, v_world), a);
    T *= occluder_visibility(lit, 1.5);
#elif SHADOW == SHADOW_SINGLE
    T = bilinear(textureGather(u_T, luv), bilinear_weights(u_T, luv));
#elif SHADOW == SHADOW_MULTI
    int i = v_slice % N_LIGHT;
    vec4 g = textureGather(u_T, luv);
    for (int j = 0; j < N_LIGHT; ++j) {
        if (j < i) g *= vec4(1.0) - textureGather(u_L[j], luv);
    }
    T = bilinear(g, bilinear_weights(u_T, luv));
#endif
#if SHADOW == SHADOW_SINGLE || SHADOW == SHADOW_MULTI
    T *= occluder_visibility(lit, 1.5);
    T *= slab_self_shadow(a, light_exponent_at(lit) / u_eye_exponent);
#endif
    vec3 col = shade(c.rgb, T, front, (front - 0.5) * u_extent);
    frag = vec4(col * a, a);
#endif
}
