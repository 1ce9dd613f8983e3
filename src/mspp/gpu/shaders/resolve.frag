// Final image: C + (1 - A) * background, encoded as sRGB (ALGORITHMS.md §2). For maximum
// intensity projection the eye buffer holds the largest s, shown through the transfer colour.
//! requires: COMPOSITE

#include "common.glsl"

uniform sampler2D u_eye;
uniform vec3 u_background;  // linear RGB

out vec4 frag;

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    vec4 e = texelFetch(u_eye, ivec2(gl_FragCoord.xy), 0);
#if COMPOSITE == 1
    vec3 c = mix(u_background, transfer(e.r).rgb, e.a);
#else
    vec3 c = e.rgb + (1.0 - e.a) * u_background;
#endif
    // Round here: the float -> 8-bit conversion rule differs between drivers (llvmpipe truncates).
    frag = vec4(floor(linear_to_srgb(c) * 255.0 + 0.5) / 255.0, 1.0);
}
