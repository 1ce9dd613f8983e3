// Slice polygons for the eye and light passes. Each vertex carries its slice number exactly as
// an integer attribute (ALGORITHMS.md §5: the flat-attribute variant of the paper's w trick).
//! requires: SPACE
// SPACE_EYE: drawn with the eye's projection; SPACE_LIGHT: with the light's.

in vec3 in_pos;
in int in_slice;

out vec3 v_tex;
out vec3 v_world;
out vec3 v_light_clip;  // light clip (x, y, w): divided per fragment (point lights)
flat out int v_slice;

void main() {
    vec4 p = vec4(in_pos, 1.0);
#if SPACE == SPACE_LIGHT
    gl_Position = u_light_vp * p;
#else
    gl_Position = u_eye_vp * p;
#endif
    v_tex = in_pos / u_extent + 0.5;
    v_world = in_pos;
    v_light_clip = (u_light_vp * p).xyw;
    v_slice = in_slice;
}
