// Slice polygons for the eye and light passes. Each vertex carries its slice number exactly as
// an integer (ALGORITHMS.md §5: the flat-attribute variant of the paper's w trick).
//! requires: SPACE CUT
// SPACE_EYE: drawn with the eye's projection; SPACE_LIGHT: with the light's.
// CUT 1: the polygons are cut here from the plane index (no vertex buffer): slice k is drawn
// as vertices 12k..12k+11, the fan of 4 triangles over the 6 vertices of cut_vertex; plane k
// lies at plane_offset(k) along u_h, the box it cuts is [u_cut_lo, u_cut_hi] (the volume's, or
// the kept part of it, grown by the slabs' reach and the raster margin). geometry.cut_polygons
// is the same cut in NumPy. CUT 0: positions and slice numbers come from a vertex buffer
// (polygons cut on the CPU per brick).
#include "groups.glsl"

#if CUT
const int FAN[12] = int[12](0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5);

vec3 cut_corner(int i) {
    return mix(u_cut_lo, u_cut_hi, vec3(ivec3(i, i >> 1, i >> 2) & 1));
}

// Vertex j (0..5) of the polygon where the plane dot(u_h, x) = d cuts the box (Rezk-Salama and
// Kolb's box-plane intersection, GPU Gems 1 ch. 39): from the corner F least along u_h three
// paths of three edges run to the opposite corner, path a flipping axes a, a+1, a+2 in turn;
// along each the offset grows, so the plane crosses it once (vertices 0, 2, 4), at the sum of
// each edge's share of the way (0 before the edge, 1 past it). Vertex 2a+1 is the crossing with
// the edge between paths a and a+1 that no path takes, where the plane crosses it, else vertex
// 2a again (a triangle of no area).
float edge_share(float d, float e0, float e1) {
    return e1 > e0 ? clamp((d - e0) / (e1 - e0), 0.0, 1.0) : float(d > e0);
}

vec3 cut_vertex(int j, float d) {
    int front = int(u_h.x < 0.0) | (int(u_h.y < 0.0) << 1) | (int(u_h.z < 0.0) << 2);
    int a = j >> 1;
    int b = (a + 1) % 3;
    int c1 = front ^ (1 << a);
    int c2 = c1 ^ (1 << b);
    vec3 p0 = cut_corner(front), p1 = cut_corner(c1), p2 = cut_corner(c2);
    vec3 p3 = cut_corner(front ^ 7);
    float e0 = dot(u_h, p0), e1 = dot(u_h, p1), e2 = dot(u_h, p2), e3 = dot(u_h, p3);
    vec3 v = p0 + edge_share(d, e0, e1) * (p1 - p0) + edge_share(d, e1, e2) * (p2 - p1)
        + edge_share(d, e2, e3) * (p3 - p2);
    if ((j & 1) == 1) {
        vec3 q0 = cut_corner(front ^ (1 << b));
        float r0 = dot(u_h, q0);
        if (d >= r0 && d <= e2 && e2 > r0) {  // an end too: a plane along an edge
            v = q0 + (d - r0) / (e2 - r0) * (p2 - q0);
        }
    }
    return v;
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
    vec3 pos = cut_vertex(FAN[gl_VertexID % 12], plane_offset(slice));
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
