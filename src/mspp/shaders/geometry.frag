// Geometry pass: the opaque surfaces' depth and their shading apart from the volume's shadow.
// Two targets: the ambient term Lc * albedo * ka and the direct term
// Lc * albedo * (1 - ka) * max(dot(n, l), 0) * V, V the surfaces' own shadow (occluders.glsl).
// The resolve adds the direct term times the volume's transmittance at the surface,
// T^(2 - tint) as for volume samples (shade.glsl), which the surface passes store per pixel.
//! requires: OCCLUDERS

#include "occluders.glsl"

in vec3 v_world;
flat in vec3 v_normal;
flat in vec3 v_color;

// Frame block: u_light_color, u_ambient, u_eye_pos, u_view_dir, u_orthographic.

layout(location = 0) out vec4 ambient_term;
layout(location = 1) out vec4 direct_term;

void main() {
    vec3 view = u_orthographic == 1 ? -u_view_dir : normalize(u_eye_pos - v_world);
    vec3 n = dot(v_normal, view) < 0.0 ? -v_normal : v_normal;  // lit from both sides
    vec3 to_light = -light_direction(v_world);
    float diffuse = max(dot(n, to_light), 0.0);
    float vis = 0.0;
    if (diffuse > 0.0) {
#if OCCLUDERS != 0
        // normal offset: look the caster map up a little off the surface, towards the light
        vis = occluder_visibility(v_world + 1.5 * caster_texel(v_world) * n, 1.0);
#else
        vis = 1.0;
#endif
    }
    vec3 base = v_color * u_light_color;
    ambient_term = vec4(base * u_ambient, 1.0);
    direct_term = vec4(base * (1.0 - u_ambient) * diffuse * vis, 1.0);
}
