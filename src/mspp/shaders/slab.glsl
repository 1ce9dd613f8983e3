// A group's slab in the box the polygons are cut from ([u_cut_lo, u_cut_hi]): the part between
// its first and last planes, whose vertices are where the box's 12 edges enter and leave it
// (rect.vert, slab.geom make covers from them). The slab is grown by SLAB_PAD along the normal
// against the rounding of the float32 plane offsets: a cover from it holds every sample.
#include "groups.glsl"

const float SLAB_PAD = 1e-5;  // world units (the box's largest side is 1)

vec3 slab_corner(int i) {
    return vec3(
        (i & 1) != 0 ? u_cut_hi.x : u_cut_lo.x,
        (i & 2) != 0 ? u_cut_hi.y : u_cut_lo.y,
        (i & 4) != 0 ? u_cut_hi.z : u_cut_lo.z
    );
}

// the offsets along u_cut_h that group's slab spans, grown by SLAB_PAD
vec2 slab_range(int group) {
    int first = group_first(group);
    float da = plane_offset(first);
    float db = plane_offset(first + group_count(group) - 1);
    return vec2(min(da, db) - SLAB_PAD, max(da, db) + SLAB_PAD);
}

// The part [a, b] of box edge e (0..11: axis e / 4, from corner k of the other axes' bits)
// inside the slab of offsets range; false where the edge misses it.
bool slab_edge(int e, vec2 range, out vec3 a, out vec3 b) {
    int axis = e / 4, k = e % 4;
    int low = axis == 0 ? k << 1 : (axis == 1 ? (k & 1) | ((k & 2) << 1) : k);
    vec3 p0 = slab_corner(low), p1 = slab_corner(low | (1 << axis));
    vec3 h = vec3(u_cut_h);
    float e0 = dot(h, p0), e1 = dot(h, p1);
    float t0 = 0.0, t1 = 1.0;
    if (e1 != e0) {
        float ta = (range.x - e0) / (e1 - e0), tb = (range.y - e0) / (e1 - e0);
        t0 = max(min(ta, tb), 0.0);
        t1 = min(max(ta, tb), 1.0);
    } else if (e0 < range.x || e0 > range.y) {
        return false;
    }
    a = mix(p0, p1, t0);
    b = mix(p0, p1, t1);
    return t0 <= t1;
}
