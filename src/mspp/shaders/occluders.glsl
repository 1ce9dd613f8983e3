// Opaque surfaces between the light and a point: the shadows meshes cast into the volume and
// onto each other, and the ground's (see mspp.methods.common, "opaque surfaces").
//! requires: OCCLUDERS
// OCCLUDERS is a sum of flags (mspp.frame.Occluders); 0: nothing blocks the light (no
// surfaces, or shadows off): visibility 1.
// OCCLUDE_MESHES: meshes through the caster map (the distance from the light of the nearest
//                 mesh surface per light texel, compared with 2 x 2 bilinear percentage-closer
//                 filtering);
// OCCLUDE_GROUND: the ground square analytically (the ray towards the light crossing it).
// Frame block: u_caster_vp, u_caster_texel, u_ground_centre, u_ground_n, u_ground_u,
// u_ground_v, u_ground_half.

#include "light.glsl"
#include "light_lookup.glsl"

#if (OCCLUDERS & OCCLUDE_MESHES) != 0
layout(binding = BINDING_CASTER) uniform sampler2D u_caster_map;  // R32F; 1e30 where no mesh
#endif

// Distance along the light: what the caster map stores.
float light_distance(vec3 world) {
    return u_point_light == 1 ? length(world - u_light_pos) : dot(world, u_wl);
}

#if OCCLUDERS != 0
// World size of one caster-map texel at `world`.
float caster_texel(vec3 world) {
    return u_point_light == 1 ? u_caster_texel * length(world - u_light_pos) : u_caster_texel;
}

float ground_visibility(vec3 x) {
    float hx = dot(u_ground_n, x - u_ground_centre);  // height above the ground
    vec3 to_light = u_point_light == 1 ? u_light_pos - x : -u_wl;
    float rate = dot(u_ground_n, to_light);
    if (abs(hx) < 1e-5 || rate == 0.0) return 1.0;  // on the ground, or light along it
    float s = -hx / rate;  // where the way to the light meets the plane
    if (s <= 0.0 || (u_point_light == 1 && s >= 1.0)) return 1.0;
    vec3 y = x + s * to_light - u_ground_centre;
    bool hit = abs(dot(y, u_ground_u)) <= u_ground_half && abs(dot(y, u_ground_v)) <= u_ground_half;
    return hit ? 0.0 : 1.0;
}

#if (OCCLUDERS & OCCLUDE_MESHES) != 0
float mesh_visibility(vec3 x, float bias_texels) {
    vec4 c = u_caster_vp * vec4(x, 1.0);
    if (c.w <= 0.0) return 1.0;
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    float d = light_distance(x) - bias_texels * caster_texel(x);
    vec4 lit = step(vec4(d), textureGather(u_caster_map, uv));
    return bilinear(lit, bilinear_weights(u_caster_map, uv));
}
#endif
#endif

// The fraction of the light that surfaces let reach `x` (0: x is in a surface's shadow).
// `bias_texels` keeps a surface from shadowing itself.
float occluder_visibility(vec3 x, float bias_texels) {
#if OCCLUDERS != 0
    float vis = 1.0;
#if (OCCLUDERS & OCCLUDE_GROUND) != 0
    vis = ground_visibility(x);
#endif
#if (OCCLUDERS & OCCLUDE_MESHES) != 0
    if (vis > 0.0) vis *= mesh_visibility(x, bias_texels);
#endif
    return vis;
#else
    return 1.0;
#endif
}
