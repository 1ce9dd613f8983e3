// The translucency kernel (ALGORITHMS.md §6): the light buffer u_T averaged over a disk of
// radius `radius` texels around pixel p (centre, 6 taps at r/2, 12 at r; bilinear reads).
// A group of k slices spreads the light k times: radius u_blur_radius * sqrt(k) (variances
// add), blur_radius() below.

#include "groups.glsl"

layout(binding = BINDING_T) uniform sampler2D u_T;

float blur_radius(int group) {
    return u_blur_radius * sqrt(float(group_count(group)));
}

float disk(vec2 p, float radius) {
    vec2 texel = 1.0 / vec2(textureSize(u_T, 0));
    vec2 uv = p * texel;
    float sum = textureLod(u_T, uv, 0.0).r;
    for (int k = 0; k < 6; ++k) {
        float a = 6.2831853 * (float(k) + 0.5) / 6.0;
        sum += textureLod(u_T, uv + 0.5 * radius * vec2(cos(a), sin(a)) * texel, 0.0).r;
    }
    for (int k = 0; k < 12; ++k) {
        float a = 6.2831853 * float(k) / 12.0;
        sum += textureLod(u_T, uv + radius * vec2(cos(a), sin(a)) * texel, 0.0).r;
    }
    return sum / 19.0;
}
