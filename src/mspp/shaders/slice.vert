// Slice polygons for the eye and light passes. Each vertex carries its slice number exactly as
// an integer (ALGORITHMS.md §5: the flat-attribute variant of the paper's w trick).
//! requires: SPACE CUT
// SPACE_EYE: drawn with the eye's projection; SPACE_LIGHT: with the light's.
// CUT 1: the polygons are cut here from the plane index (no vertex buffer): slice k is drawn
// as vertices 12k..12k+11, the fan of 4 triangles over the 6 vertices of cut_vertex; plane k
// lies at cut_plane(k) along u_cut_h, the box it cuts is [u_cut_lo, u_cut_hi] (the volume's,
// or the kept part of it, grown by the slabs' reach and the raster margin). In float64 as the
// CPU's cut, so the images are those of the CPU's polygons; geometry.cut_polygons is the same
// cut in NumPy. CUT 0: positions and slice numbers come from a vertex buffer
// (polygons cut on the CPU per brick).
#if CUT
const int FAN[12] = int[12](0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5);

dvec3 cut_corner(int i) {
    return dvec3(
        (i & 1) != 0 ? u_cut_hi.x : u_cut_lo.x,
        (i & 2) != 0 ? u_cut_hi.y : u_cut_lo.y,
        (i & 4) != 0 ? u_cut_hi.z : u_cut_lo.z
    );
}

// Where plane d crosses the edge between corners i and j (offsets e along the normal), computed
// as the CPU's cut does (geometry._edge_hits, float64: from the corner of the lower index), so
// that the vertices, rounded to float32, are those the CPU cut gave.
dvec3 cut_edge(int i, int j, double d, double e[8]) {
    int i0 = min(i, j), i1 = max(i, j);
    dvec3 p0 = cut_corner(i0), p1 = cut_corner(i1);
    precise double den = e[i1] - e[i0];
    precise double t = clamp((d - e[i0]) / (den != 0.0lf ? den : 1.0lf), 0.0lf, 1.0lf);
    precise dvec3 v = p0 + t * (p1 - p0);
    return v;
}

// The polygon where the plane dot(u_cut_h, x) = d cuts the box (Rezk-Salama and Kolb's
// box-plane intersection, GPU Gems 1 ch. 39): from the corner F least along the normal three
// paths of three edges run to the opposite corner, path a flipping axes a, a+1, a+2 in turn;
// along each the offset grows, so the plane crosses it once (v[0], v[2], v[4]). v[2a+1] is
// the crossing with the edge between paths a and a+1 that no path takes (from F flipped in
// axis a+1 to path a's third corner), where the plane crosses it (an end too: a plane along an
// edge), else v[2a] again. A plane off the box, or touching it at an end, gets that end.
void cut_hexagon(double d, out dvec3 v[6]) {
    double e[8];
    for (int i = 0; i < 8; ++i) {
        dvec3 c = cut_corner(i);
        precise double o = c.x * u_cut_h.x + c.y * u_cut_h.y + c.z * u_cut_h.z;
        e[i] = o;
    }
    int front = int(u_cut_h.x < 0.0lf) | (int(u_cut_h.y < 0.0lf) << 1)
        | (int(u_cut_h.z < 0.0lf) << 2);
    for (int a = 0; a < 3; ++a) {
        int b = (a + 1) % 3;
        int path[4] = int[4](front, front ^ (1 << a), front ^ (1 << a) ^ (1 << b), front ^ 7);
        int k = int(d > e[path[1]]) + int(d > e[path[2]]);  // the path's edge the plane crosses
        dvec3 p = cut_edge(path[k], path[k + 1], d, e);
        if (d <= e[front]) {
            p = cut_corner(front);
        } else if (d >= e[front ^ 7]) {
            p = cut_corner(front ^ 7);
        }
        v[2 * a] = p;
        int q0 = front ^ (1 << b);
        double r0 = e[q0], r1 = e[path[2]];
        v[2 * a + 1] = d >= r0 && d <= r1 && r1 > r0 ? cut_edge(q0, path[2], d, e) : p;
    }
}

// Vertex f (0..5) of plane d's polygon in the CPU's order (geometry._polygons): its distinct
// vertices (the hexagon's repeats are neighbours) sorted by their angle about their centroid in
// the plane basis of geometry._plane_basis, counter-clockwise; past the last, the last (the
// fan's remaining triangles have no area). The order decides the fan's triangles, and with
// them the rasteriser's rounding of the interpolated sample positions: the CPU's triangles
// give the CPU's images.
dvec3 cut_vertex(int f, double d) {
    dvec3 raw[6];
    cut_hexagon(d, raw);
    dvec3 v[6];
    int count = 0;
    for (int j = 0; j < 6; ++j) {
        if (count == 0 || distance(raw[j], v[count - 1]) > 1e-9lf) {
            v[count++] = raw[j];
        }
    }
    if (count > 1 && distance(v[count - 1], v[0]) <= 1e-9lf) {
        --count;
    }
    if (count < 3) {
        return raw[0];
    }
    dvec3 centre = dvec3(0.0lf);
    for (int j = 0; j < count; ++j) {
        centre += v[j];
    }
    centre /= double(count);
    dvec3 n = u_cut_h / length(u_cut_h);
    dvec3 helper = abs(n.x) < 0.9lf ? dvec3(1.0lf, 0.0lf, 0.0lf) : dvec3(0.0lf, 1.0lf, 0.0lf);
    dvec3 bu = normalize(cross(helper, n));
    dvec3 bv = cross(n, bu);
    float angle[6];
    for (int j = 0; j < count; ++j) {
        dvec3 rel = v[j] - centre;
        angle[j] = atan(float(dot(rel, bv)), float(dot(rel, bu)));
    }
    int want = min(f, count - 1);
    for (int j = 0; j < count; ++j) {
        int rank = 0;
        for (int i = 0; i < count; ++i) {
            rank += int(angle[i] < angle[j] || (angle[i] == angle[j] && i < j));
        }
        if (rank == want) {
            return v[j];
        }
    }
    return v[0];
}

// plane k's offset, as geometry.slice_distances computes it
double cut_plane(int k) {
    int j = u_cut_reverse == 1 ? u_slice_count - 1 - k : k;
    precise double d = u_cut_d.x + (double(j) + 0.5lf) * u_cut_d.y;
    return d;
}
#else
in vec3 in_pos;
in int in_slice;
#endif

out vec3 v_tex;
out vec3 v_world;
out vec3 v_light_clip;  // light clip (x, y, w): divided per fragment (point lights)
flat out int v_slice;

void main() {
#if CUT
    int slice = gl_VertexID / 12;
    vec3 pos = vec3(cut_vertex(FAN[gl_VertexID % 12], cut_plane(slice)));
#else
    int slice = in_slice;
    vec3 pos = in_pos;
#endif
    vec4 p = vec4(pos, 1.0);
#if SPACE == SPACE_LIGHT
    gl_Position = u_light_vp * p;
#else
    gl_Position = u_eye_vp * p;
#endif
    v_tex = pos / u_extent + 0.5;
    v_world = pos;
    v_light_clip = (u_light_vp * p).xyw;
    v_slice = slice;
}
