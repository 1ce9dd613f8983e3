// Opaque surfaces (meshes and the ground) in world space: position, flat normal, colour.
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;

uniform mat4 u_mvp;  // world -> clip of the target (the eye, or the light for the caster map)

out vec3 v_world;
flat out vec3 v_normal;
flat out vec3 v_color;

void main() {
    gl_Position = u_mvp * vec4(in_pos, 1.0);
    v_world = in_pos;
    v_normal = in_normal;
    v_color = in_color;
}
