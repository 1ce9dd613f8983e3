// MSPP's attenuation rectangles (ALGORITHMS.md §5) from the group's planes alone, no vertex
// buffer: group g is vertices 6g .. 6g + 5, two triangles over a light-buffer rectangle on texel
// boundaries that holds every texel the group's light pass can write. That is the light-space
// projection of the part of the polygons' box [u_cut_lo, u_cut_hi] between the group's first
// and last planes (its vertices: where the box edges enter and leave that slab), the slab
// grown by SLAB_PAD along the normal against the rounding of the float32 plane offsets, and
// two texels more on every side; a slab that misses the box gets an empty triangle.
// A rectangle larger than the smallest is harmless: outside the texels the light pass wrote,
// every L_j is 0, the attenuation pass's factor exactly 1 and A * 1 = A. So this draws the image
// methods.common.light_regions's rectangles (from the planes' edge crossings, on the CPU) do.
#include "groups.glsl"

const float SLAB_PAD = 1e-5;  // world units (the box's largest side is 1)
const int RECT[12] = int[12](0, 1, 2, 1, 2, 3, 0, 1, 2, 3, 0, 3);  // (x, y) of each vertex

vec3 rect_corner(int i) {
    return vec3(
        (i & 1) != 0 ? u_cut_hi.x : u_cut_lo.x,
        (i & 2) != 0 ? u_cut_hi.y : u_cut_lo.y,
        (i & 4) != 0 ? u_cut_hi.z : u_cut_lo.z
    );
}

void main() {
    int group = gl_VertexID / 6;
    int corner = gl_VertexID % 6;
    int first = group_first(group);
    float da = plane_offset(first);
    float db = plane_offset(first + group_count(group) - 1);
    float lo_d = min(da, db) - SLAB_PAD;
    float hi_d = max(da, db) + SLAB_PAD;
    vec3 h = vec3(u_cut_h);
    float size = float(u_light_size);
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
    for (int axis = 0; axis < 3; ++axis) {
        for (int c = 0; c < 8; ++c) {
            if ((c & (1 << axis)) != 0) {
                continue;
            }
            vec3 p0 = rect_corner(c), p1 = rect_corner(c | (1 << axis));
            float e0 = dot(h, p0), e1 = dot(h, p1);
            // the part of the edge inside the slab: parameters [t0, t1] of p0 + t (p1 - p0)
            float t0 = 0.0, t1 = 1.0;
            if (e1 != e0) {
                float ta = (lo_d - e0) / (e1 - e0), tb = (hi_d - e0) / (e1 - e0);
                t0 = max(min(ta, tb), 0.0);
                t1 = min(max(ta, tb), 1.0);
            } else if (e0 < lo_d || e0 > hi_d) {
                t0 = 1.0;
                t1 = 0.0;
            }
            if (t0 > t1) {
                continue;
            }
            for (int k = 0; k < 2; ++k) {
                vec3 p = mix(p0, p1, k == 0 ? t0 : t1);
                vec4 q = u_light_vp * vec4(p, 1.0);
                vec2 texel = (q.xy / q.w * 0.5 + 0.5) * size;
                lo = min(lo, texel);
                hi = max(hi, texel);
            }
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
