// Fused MSPP's covers (ALGORITHMS.md §7) made from the group's planes alone, no vertex buffer:
// group g is vertices SLAB_VERTICES g .. SLAB_VERTICES (g + 1) - 1, a fan over the convex hull,
// in normalised device coordinates of the eye (SPACE_EYE) or the light (SPACE_LIGHT), of the
// group's slab (slab.glsl: the part of the polygons' box between its first and last planes),
// grown by MARGIN_TEXELS
// texels of the light buffer (the light pass: the eye pass's bilinear reads of T_j reach beyond
// the slab) and HULL_PAD in every direction: the hull of each vertex shifted by that much along
// both axes, as geometry._cover grows it. A slab reaching behind the eye gets the full screen,
// one that misses the box no area.
// The cover only has to hold the fragments whose ray meets the slab inside the box: a fused
// pass's fragment elsewhere walks its ray through the group's planes, meets no sample and
// stores what it read (the eye colour, the light's A and T_j = A), so any such cover draws the
// image geometry.slab_hulls_seen's covers (the same hulls, on the CPU) do.
// Each vertex finds the whole hull (gift wrapping, at most SLAB_HULL vertices: the slab's part
// of the box has at most 12 and the growth adds 4) and takes its own; a march that does not
// close in that many steps (SLAB_HULL, mspp.frame) (rounding) takes the points' bounding
// rectangle instead.
//! requires: SPACE MARGIN_TEXELS
#include "slab.glsl"

const float HULL_PAD = 1e-5;  // NDC
const int SLAB_VERTICES = 3 * (SLAB_HULL - 2);
const int SLAB_POINTS = 96;  // 12 edges x 2 ends x 4 shifts

flat out int v_group;

vec4 slab_clip(vec3 p) {
#if SPACE == SPACE_LIGHT
    return u_light_vp * vec4(p, 1.0);
#else
    return u_eye_vp * vec4(p, 1.0);
#endif
}

void main() {
    int group = gl_VertexID / SLAB_VERTICES;
    int v = gl_VertexID % SLAB_VERTICES;
    vec2 range = slab_range(group);
    float grow = HULL_PAD + 2.0 * float(MARGIN_TEXELS) / float(u_light_size);

    // the slab's vertices, each shifted by +-grow along x and along y
    vec2 pts[SLAB_POINTS];
    int count = 0;
    bool behind = false;
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
    for (int e = 0; e < 12; ++e) {
        vec3 ends[2];
        if (!slab_edge(e, range, ends[0], ends[1])) {
            continue;
        }
        for (int k = 0; k < 2; ++k) {
            vec4 q = slab_clip(ends[k]);
            behind = behind || q.w <= 1e-9;
            vec2 ndc = q.xy / q.w;
            pts[count++] = ndc + vec2(grow, 0.0);
            pts[count++] = ndc - vec2(grow, 0.0);
            pts[count++] = ndc + vec2(0.0, grow);
            pts[count++] = ndc - vec2(0.0, grow);
            lo = min(lo, ndc - grow);
            hi = max(hi, ndc + grow);
        }
    }

    vec2 hull[SLAB_HULL];
    int size = 0;
    if (behind) {
        hull[0] = vec2(-1.0, -1.0);
        hull[1] = vec2(1.0, -1.0);
        hull[2] = vec2(1.0, 1.0);
        hull[3] = vec2(-1.0, 1.0);
        size = 4;
    } else if (count > 0) {
        int start = 0;  // the lexicographically smallest point (x, then y)
        for (int i = 1; i < count; ++i) {
            if (pts[i].x < pts[start].x || (pts[i].x == pts[start].x && pts[i].y < pts[start].y)) {
                start = i;
            }
        }
        int cur = start;
        bool closed = false;
        for (int s = 0; s < SLAB_HULL && !closed; ++s) {
            hull[size++] = pts[cur];
            int next = -1;
            for (int i = 0; i < count; ++i) {
                if (pts[i] == pts[cur]) {
                    continue;
                }
                if (next < 0) {
                    next = i;
                    continue;
                }
                vec2 a = pts[next] - pts[cur], b = pts[i] - pts[cur];
                float turn = a.x * b.y - a.y * b.x;
                if (turn < 0.0 || (turn == 0.0 && dot(b, b) > dot(a, a))) {
                    next = i;  // right of cur -> next, or on it and farther: more clockwise
                }
            }
            closed = next < 0 || pts[next] == pts[start];
            cur = next;
        }
        if (!closed) {  // the bounding rectangle holds the hull
            hull[0] = lo;
            hull[1] = vec2(hi.x, lo.y);
            hull[2] = hi;
            hull[3] = vec2(lo.x, hi.y);
            size = 4;
        }
    }
    // the fan (0, t + 1, t + 2): triangle t = v / 3; past the hull's last vertex, no area
    int t = v / 3, corner = v % 3;
    int at = corner == 0 ? 0 : t + corner;
    vec2 p = size == 0 ? vec2(0.0) : hull[0];
    if (t + 2 < size) {
        p = hull[at];
    }
    gl_Position = vec4(p, 0.0, 1.0);
    v_group = group;
}
