// The translucency kernel (ALGORITHMS.md §6): the light buffer u_T averaged over a disk of
// radius `radius` texels around pixel p (centre, 6 taps at r/2, 12 at r; bilinear reads).
// u_blur_radius is the radius for one carry of a whole group (half-angle: one slice; MSPP and
// fused MSPP: u_group_size slices), set by the planner so that the blurs' variances add up to
// translucency's spread per world unit of light path (planner.scatter_variance; the planner
// mirrors these taps, bilinear reads included: planner.disk_variance). A short last group's
// carry spreads over fewer slices: the radius scales by sqrt(count / n) (variances add).

#include "groups.glsl"

layout(binding = BINDING_T) uniform sampler2D u_T;

float blur_radius(int group) {
    return u_blur_radius * sqrt(float(group_count(group)) / float(u_group_size));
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
