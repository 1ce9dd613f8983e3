// Final image: C + (1 - A) * background, encoded as sRGB (ALGORITHMS.md §2). For maximum
// intensity projection the eye buffer holds the largest s (alpha 1 where the box is drawn),
// shown as the transfer colour over the background with the transfer opacity there; the
// planner scales the MIP's opacities so that the function's largest is 1 (planner.mip_lut).
//! requires: COMPOSITE GEOMETRY TRANSPARENT
// GEOMETRY 1: where an opaque surface is, it replaces the background: its ambient term plus its
// direct term times the volume's transmittance there, T^(2 - tint) (geometry.frag).
// TRANSPARENT 1: the background is left out. Alpha is the coverage (the volume's opacity, 1
// over a surface) and the colour straight, premultiplied / alpha, so that the image
// composited over the background in linear light is the opaque one; where nothing is drawn
// the pixel is the background colour with alpha 0.

#include "common.glsl"

// Frame block: u_background (linear RGB), u_tint_exponent.
layout(binding = BINDING_EYE) uniform sampler2D u_eye;
#if GEOMETRY == 1
layout(binding = BINDING_DEPTH) uniform sampler2D u_depth;
layout(binding = BINDING_SURFACE_AMBIENT) uniform sampler2D u_surface_ambient;
layout(binding = BINDING_SURFACE_DIRECT) uniform sampler2D u_surface_direct;
layout(binding = BINDING_SURFACE_T) uniform sampler2D u_surface_T;
#endif

out vec4 frag;

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 e = texelFetch(u_eye, p, 0);
    vec3 behind = u_background;
    float behind_a = TRANSPARENT == 1 ? 0.0 : 1.0;  // the background's coverage
#if GEOMETRY == 1
    if (texelFetch(u_depth, p, 0).r < 1.0) {
        vec3 T = pow(vec3(texelFetch(u_surface_T, p, 0).r), u_tint_exponent);
        behind = texelFetch(u_surface_ambient, p, 0).rgb
            + texelFetch(u_surface_direct, p, 0).rgb * T;
        behind_a = 1.0;
    }
#endif
#if COMPOSITE == COMPOSITE_MIP
    vec4 t = transfer(e.r);
    float a = t.a * e.a;
    vec3 c = a * t.rgb + (1.0 - a) * behind_a * behind;  // premultiplied
#else
    float a = e.a;
    vec3 c = e.rgb + (1.0 - a) * behind_a * behind;
#endif
    float alpha = a + (1.0 - a) * behind_a;
    // Round here: the float -> 8-bit conversion rule differs between drivers (llvmpipe truncates).
    float alpha8 = floor(clamp(alpha, 0.0, 1.0) * 255.0 + 0.5) / 255.0;
    vec3 straight = alpha8 > 0.0 ? c / alpha : u_background;
    frag = vec4(floor(linear_to_srgb(straight) * 255.0 + 0.5) / 255.0, alpha8);
}
