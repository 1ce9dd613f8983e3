// MSPP's attenuation rectangles (ALGORITHMS.md §5) from the group's planes alone, no vertex
// buffer: group g is vertices 6g .. 6g + 5, two triangles over a light-buffer rectangle on texel
// boundaries that holds every texel the group's light pass can write: the light-space bounds
// of the group's slab (slab.glsl) and two texels more on every side; a slab that misses the
// box gets an empty triangle.
// A rectangle larger than the smallest is harmless: outside the texels the light pass wrote,
// every L_j is 0, the attenuation pass's factor exactly 1 and A * 1 = A. So this draws the image
// methods.common.light_regions's rectangles (from the planes' edge crossings, on the CPU) do.
#include "slab.glsl"

const int RECT[12] = int[12](0, 1, 2, 1, 2, 3, 0, 1, 2, 3, 0, 3);  // (x, y) of each vertex

void main() {
    int group = gl_VertexID / 6;
    int corner = gl_VertexID % 6;
    vec2 range = slab_range(group);
    float size = float(u_light_size);
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
    for (int e = 0; e < 12; ++e) {
        vec3 ends[2];
        if (!slab_edge(e, range, ends[0], ends[1])) {
            continue;
        }
        for (int k = 0; k < 2; ++k) {
            vec4 q = u_light_vp * vec4(ends[k], 1.0);
            vec2 texel = (q.xy / q.w * 0.5 + 0.5) * size;
            lo = min(lo, texel);
            hi = max(hi, texel);
        }
    }
    vec2 a = clamp(floor(lo) - 2.0, 0.0, size);
    vec2 b = clamp(ceil(hi) + 2.0, 0.0, size);
    if (!(b.x > a.x && b.y > a.y)) {
        b = a;  // nothing in the slab: no area
    }
    vec4 r = vec4(a, b) / size * 2.0 - 1.0;  // (x0, y0, x1, y1) in NDC
    gl_Position = vec4(r[RECT[2 * corner]], r[RECT[2 * corner + 1]], 0.0, 1.0);
}
