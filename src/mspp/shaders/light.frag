// Light pass: attenuate the light by the slice's opacity for the light-path step.
//! requires: N_TARGETS CLIP
// CLIP 1: fragments outside the box (of polygons cut from a grown box) are discarded (eye.frag).
// N_TARGETS 0: one buffer, T <- T * (1 - alpha) by multiplicative blending (half-angle, §4).
// N_TARGETS n: MRT; a fragment of group slot i = slice % n writes alpha to L_i and
//              blend-neutral 0 to the others (additive blending onto targets cleared to 0;
//              MSPP, §5).
// The light buffers hold the volume's transmittance only: the surfaces' shadows come from the
// caster map, which every reader multiplies in (occluders.glsl).

#include "common.glsl"
#include "light.glsl"
#include "clip.glsl"

in vec3 v_tex;
in vec3 v_world;
flat in int v_slice;

#if N_TARGETS == 0
out vec4 frag;
#else
layout(location = 0) out vec4 frag[N_TARGETS];
#endif

void main() {
    if (!owned(v_tex)) discard;  // another rank's (sort-last, mspp.mpi)
#if PREINT == 1
    // the slab from this plane to the next along the light ray, its part inside what is kept
    // (clip.glsl, kept_segment): what is cut away casts no shadow
    vec3 step = plane_step(light_direction(v_world));
    vec3 origin = v_tex, span = step;
    float u0 = 0.0, u1 = 1.0;
    if (!sample_segment(v_tex, step, v_slice == 0, origin, span, u0, u1)) discard;
    float e = light_exponent_at(v_world) * (u1 - u0) * length(span) / length(step);
    float a = classify_slab(v_tex, origin + u0 * span, origin + u1 * span, e).a;
#else
    // point-sampled: the sample is the plane point, its step the stack's
#if CLIP == 1
    if (!inside_box(v_tex)) discard;
#endif
    if (clipped(v_world)) discard;
    float a = classify_slab(v_tex, v_tex, v_tex, light_exponent_at(v_world)).a;
#endif
    if (a <= 0.0) discard;
#if N_TARGETS == 0
    frag = vec4(1.0 - a);
#else
    int i = v_slice % N_TARGETS;
    for (int j = 0; j < N_TARGETS; ++j) {
        frag[j] = vec4(j == i ? a : 0.0);
    }
#endif
}
