// Translucency (ALGORITHMS.md §6): the light buffer carried to the next slice (half-angle) or
// group (MSPP) is blurred with a disk of radius u_blur_radius * sqrt(group slices) texels
// (centre, 6 taps at r/2, 12 at r, bilinear reads), an approximation of forward scattering.
//! requires: N_LIGHT
// N_LIGHT 0: T' = blur(T) (half-angle; the slice's light pass then attenuates T').
// N_LIGHT n: A' = blur(A) * prod_j (1 - L_j) (MSPP's attenuation pass; the group's own light
//            buffers stay sharp, as they are within the group).

#include "disk.glsl"
#if N_LIGHT > 0
layout(binding = BINDING_L0) uniform sampler2D u_L[N_LIGHT];
#endif

flat in int v_group;
out vec4 frag;

void main() {
    float t = disk(gl_FragCoord.xy, blur_radius(v_group));
#if N_LIGHT > 0
    ivec2 p = ivec2(gl_FragCoord.xy);
    for (int j = 0; j < N_LIGHT; ++j) {
        t *= 1.0 - texelFetch(u_L[j], p, 0).r;
    }
#endif
    frag = vec4(t);
}
