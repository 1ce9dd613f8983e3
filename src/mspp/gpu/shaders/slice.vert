// Slice polygons for the eye and light passes. Each vertex carries its slice number exactly as
// an integer attribute (ALGORITHMS.md §5: the flat-attribute variant of the paper's w trick).

in vec3 in_pos;
in int in_slice;

uniform mat4 u_mvp;        // world -> clip of the target being drawn (eye or light)
uniform mat4 u_light_vp;   // world -> light clip, for the light-buffer coordinate
uniform vec3 u_extent;     // box size; texture coordinates map linearly onto the box

out vec3 v_tex;
out vec3 v_world;
out vec3 v_light_clip;  // light clip (x, y, w): divided per fragment (point lights)
flat out int v_slice;

void main() {
    vec4 p = vec4(in_pos, 1.0);
    gl_Position = u_mvp * p;
    v_tex = in_pos / u_extent + 0.5;
    v_world = in_pos;
    v_light_clip = (u_light_vp * p).xyw;
    v_slice = in_slice;
}
