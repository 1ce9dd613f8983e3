// One triangle covering the viewport, from gl_VertexID alone (no vertex buffer). A pass for
// group g draws vertices 3g .. 3g + 2, so v_group tells the fragment shader its group.
flat out int v_group;

void main() {
    int v = gl_VertexID % 3;
    vec2 p = vec2(float((v << 1) & 2), float(v & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
    v_group = gl_VertexID / 3;
}
