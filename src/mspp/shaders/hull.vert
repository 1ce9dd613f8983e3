// A group's screen-space (or light-space) cover, already in normalised device coordinates,
// each vertex carrying the number of the group it covers.
in vec2 in_ndc;
in int in_group;
flat out int v_group;

void main() {
    gl_Position = vec4(in_ndc, 0.0, 1.0);
    v_group = in_group;
}
