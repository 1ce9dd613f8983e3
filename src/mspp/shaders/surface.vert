// Opaque surfaces (meshes and the ground) in world space: position, flat normal, colour.
//! requires: SPACE
// SPACE_EYE: the eye's projection (geometry pass); SPACE_CASTER: the caster map's.
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;

out vec3 v_world;
flat out vec3 v_normal;
flat out vec3 v_color;

void main() {
#if SPACE == SPACE_CASTER
    gl_Position = u_caster_vp * vec4(in_pos, 1.0);
#else
    gl_Position = u_eye_vp * vec4(in_pos, 1.0);
#endif
    v_world = in_pos;
    v_normal = in_normal;
    v_color = in_color;
}
