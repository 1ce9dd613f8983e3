// Fused MSPP's covers (ALGORITHMS.md §7) made from the group's planes alone, no vertex buffer:
// group g is one input triangle (vertices 3g .. 3g + 2, group.vert), and this makes the
// group's cover once from it: the convex hull, in normalised device coordinates of the eye
// (SPACE_EYE) or the light (SPACE_LIGHT), of the group's slab (slab.glsl: the part of the
// polygons' box between its first and last planes), grown by MARGIN_TEXELS texels of the light
// buffer (the light pass: the eye pass's bilinear reads of T_j reach beyond the slab), HULL_PAD
// and an eighth of a pixel of its raster in every direction: the hull of each vertex shifted
// by that much along both axes (geometry._cover grows the CPU's covers the same way, without
// the eighth of a pixel). A slab reaching behind the eye gets the full screen, one that misses the box none.
// The cover only has to hold the fragments whose ray meets the slab inside the box: a fused
// pass's fragment elsewhere walks its ray through the group's planes, meets no sample and
// stores what it read (the eye colour, the light's A and T_j = A), so any such cover draws the
// image geometry.slab_hulls_seen's covers (the same hulls, on the CPU) do. What it must not do
// is draw a pixel twice (the passes read and write their images once per pixel), or miss one
// of those. The eighth of a pixel and the ring's cleaning below see to both: with the growth of
// HULL_PAD alone (slab.vert's, before) the hull's vertices came in clusters a thousandth of a
// pixel apart, whose long thin fan triangles the rasteriser's snapping folded over their
// neighbours (a pixel drawn two or three times: in 9 of 160 random views and rasters, axis-
// aligned ones among them), and a pixel on the cover's edge could fall either side of it.
// Made once per group, not per vertex: the hull of the slab's at most 24 projected vertices by
// gift wrapping (at most SLAB_HULL - 4 of them), then its Minkowski sum with the diamond of
// the shifts (each hull vertex with the diamond corners whose normal sectors its own normal
// cone meets, as geometry._covers pairs them); a march that does not close in that many steps
// (rounding) takes the points' bounding rectangle, grown, instead. It is drawn as the CPU's
// covers are, a fan from its lexicographically smallest vertex, in one strip.
//! requires: SPACE MARGIN_TEXELS
#include "slab.glsl"

layout(triangles) in;
layout(triangle_strip, max_vertices = SLAB_STRIP) out;

flat in int v_group_in[];
flat out int v_group;

const float HULL_PAD = 1e-5;  // NDC
const int SLAB_POINTS = 24;  // 12 edges x 2 ends

vec4 slab_clip(vec3 p) {
#if SPACE == SPACE_LIGHT
    return u_light_vp * vec4(p, 1.0);
#else
    return u_eye_vp * vec4(p, 1.0);
#endif
}

// The diamond corner k (0: +x, 1: +y, 2: -x, 3: -y; counter-clockwise) of radius r.
vec2 corner(int k, float r) {
    vec2 c = (k & 1) == 0 ? vec2(r, 0.0) : vec2(0.0, r);
    return k < 2 ? c : -c;
}

// The diamond corner whose normal sector (a quarter turn about its axis) holds the outward
// normal (e.y, -e.x) of a counter-clockwise edge e; on a sector's edge, the x corner.
int sector(vec2 e) {
    vec2 n = vec2(e.y, -e.x);
    return abs(n.x) >= abs(n.y) ? (n.x >= 0.0 ? 0 : 2) : (n.y >= 0.0 ? 1 : 3);
}

void emit(vec2 p) {
    gl_Position = vec4(p, 0.0, 1.0);
    v_group = v_group_in[0];
    EmitVertex();
}

void main() {
    vec2 range = slab_range(v_group_in[0]);
    // the raster's pixel extents in NDC: the larger (coarse) and the smaller (fine)
#if SPACE == SPACE_LIGHT
    float coarse = 2.0 / float(u_light_size), fine = coarse;
#else
    float coarse = 2.0 / min(u_size.x, u_size.y), fine = 2.0 / max(u_size.x, u_size.y);
#endif
    float grow = HULL_PAD + 2.0 * float(MARGIN_TEXELS) / float(u_light_size) + 0.125 * coarse;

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
            pts[count++] = ndc;
            lo = min(lo, ndc);
            hi = max(hi, ndc);
        }
    }
    if (count == 0) {
        return;  // the slab misses the box
    }

    vec2 ring[SLAB_HULL];
    int size = 0;
    vec2 hull[SLAB_HULL - 4];
    int n = 0;
    bool closed = behind;
    if (!behind) {
        int start = 0;  // the lexicographically smallest point (x, then y)
        for (int i = 1; i < count; ++i) {
            if (pts[i].x < pts[start].x || (pts[i].x == pts[start].x && pts[i].y < pts[start].y)) {
                start = i;
            }
        }
        int cur = start;
        for (int s = 0; s < SLAB_HULL - 4 && !closed; ++s) {
            hull[n++] = pts[cur];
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
    }
    bool rectangle = behind || !closed;  // behind the eye, or a march that did not close
    if (!rectangle && n == 1) {  // a point: the diamond about it
        for (int k = 0; k < 4; ++k) {
            ring[size++] = hull[0] + corner(k, grow);
        }
    } else if (!rectangle) {
        // hull vertex i takes the corners from its incoming edge's sector to its outgoing
        // edge's, counter-clockwise: n + 4 in all, the normals turning once round (more only
        // where rounding has turned one back: then the grown bounding rectangle)
        for (int i = 0; i < n && !rectangle; ++i) {
            vec2 v = hull[i];
            int k = sector(v - hull[(i + n - 1) % n]);
            int last = sector(hull[(i + 1) % n] - v);
            for (int step = 0; step < 4; ++step) {
                if (size == SLAB_HULL) {
                    rectangle = true;
                    break;
                }
                ring[size++] = v + corner(k, grow);
                if (k == last) {
                    break;
                }
                k = (k + 1) % 4;
            }
        }
    }
    // Drop each vertex less than 1/128 pixel outside the chord between its neighbours (or
    // inside it: rounding), until none is: every fan triangle then stands at least that high,
    // more than the rasteriser's snapping to 1/256 pixel can move two of its vertices towards
    // each other, so none folds over its neighbour; the at most SLAB_HULL - 3 drops take off
    // less than the eighth of a pixel of growth.
    float keep = fine / 128.0;
    bool dropped = !rectangle;
    for (int sweep = 0; sweep < SLAB_HULL && dropped; ++sweep) {
        dropped = false;
        for (int i = 0; i < size && size > 3; ++i) {
            vec2 a = ring[(i + size - 1) % size], b = ring[i], c = ring[(i + 1) % size];
            vec2 ac = c - a, ab = b - a;
            float out_of_chord = (ac.y * ab.x - ac.x * ab.y) / max(length(ac), 1e-30);
            if (out_of_chord < keep) {
                for (int j = i; j + 1 < size; ++j) {
                    ring[j] = ring[j + 1];
                }
                --size;
                dropped = true;
                break;
            }
        }
    }
    if (rectangle || size < 3) {  // the full screen behind the eye, else the grown bounds
        vec2 a = behind ? vec2(-1.0) : lo - grow, b = behind ? vec2(1.0) : hi + grow;
        ring[0] = a;
        ring[1] = vec2(b.x, a.y);
        ring[2] = b;
        ring[3] = vec2(a.x, b.y);
        size = 4;
    }
    // the fan (0, i, i + 1) over the ring from its lexicographically smallest vertex, as the
    // CPU's covers are fanned, counter-clockwise, in one strip: n - 1, 0, n - 2, 0, ..., 1
    // (each second triangle has two equal vertices: no area)
    int first = 0;
    for (int i = 1; i < size; ++i) {
        vec2 p = ring[i], q = ring[first];
        if (p.x < q.x || (p.x == q.x && p.y < q.y)) {
            first = i;
        }
    }
    for (int i = size - 1; i >= 1; --i) {
        emit(ring[(first + i) % size]);
        if (i > 1) {
            emit(ring[first]);
        }
    }
    EndPrimitive();
}
