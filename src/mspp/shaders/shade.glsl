// The light reaching a sample and its colour (ALGORITHMS.md §2, §6), shared by every eye pass.
//! requires: SHADING TINT
// SHADING 0: emission-absorption with the volume shadow only;
//         1: gradient-based Blinn-Phong (central differences) multiplied by the volume shadow.
//
// Chromatic attenuation: a sample attenuates channel c by (1 - alpha)^(2 - tint_c), so with
// tint = 1 it is the grey (1 - alpha) of §4 and a channel the medium transmits less is absorbed
// more. The exponent form composes over any number of samples and is step-size consistent, and
// the product over the light path is then T^(2 - tint_c) for the grey transmittance T: the
// light buffers stay scalar and the tint is applied here. TINT 0: a grey (white) tint, the
// exponents are all 1 and the pow is left out.

// Frame block: u_light_color, u_ambient, u_tint_exponent; for Phong u_eye_pos, u_view_dir,
// u_orthographic, u_voxel, u_diffuse, u_specular, u_shininess.

#include "light.glsl"

#if SHADING == 1
// World-space gradient of s by central differences (texture space scaled by the box).
vec3 gradient(vec3 tex) {
    vec3 dx = vec3(u_voxel.x, 0.0, 0.0), dy = vec3(0.0, u_voxel.y, 0.0);
    vec3 dz = vec3(0.0, 0.0, u_voxel.z);
    vec3 g = vec3(sample_s(tex + dx) - sample_s(tex - dx), sample_s(tex + dy) - sample_s(tex - dy),
                  sample_s(tex + dz) - sample_s(tex - dz));
    return g / (2.0 * u_voxel * u_extent);
}
#endif

vec3 shade(vec3 albedo, float T, vec3 tex, vec3 world) {
#if TINT == 1
    vec3 Tc = pow(vec3(T), u_tint_exponent);
#else
    vec3 Tc = vec3(T);
#endif
#if SHADING == 1
    vec3 g = gradient(tex);
    float len = length(g);
    float diffuse = 1.0, spec = 0.0;
    if (len > 1e-4) {
        vec3 n = -g / len;  // outward: from dense to empty
        vec3 v = u_orthographic == 1 ? -u_view_dir : normalize(u_eye_pos - world);
        vec3 to_light = -light_direction(world);
        vec3 h = normalize(to_light + v);
        diffuse = max(dot(n, to_light), 0.0);
        spec = pow(max(dot(n, h), 0.0), u_shininess);
    }
    vec3 direct = Tc * (u_diffuse * diffuse * albedo + u_specular * spec);
    return u_light_color * (u_ambient * albedo + (1.0 - u_ambient) * direct);
#else
    return albedo * u_light_color * (u_ambient + (1.0 - u_ambient) * Tc);
#endif
}
