// One point-free triangle per group, vertices 3g .. 3g + 2, for slab.geom to make the group's
// cover from (it reads only the group's number).
flat out int v_group_in;

void main() {
    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
    v_group_in = gl_VertexID / 3;
}
