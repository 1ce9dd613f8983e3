// The light at a point (ALGORITHMS.md §1, §4): a directional light travels along u_wl
// everywhere, a point light away from u_light_pos. The light-path length of one slice step is
// dh / |dot(wl(x), h)|, so for a point light it is evaluated per fragment.

// Frame block: u_point_light, u_light_pos, u_wl, u_h, u_light_exponent.

// Unit direction in which the light travels at `world`.
vec3 light_direction(vec3 world) {
    return u_point_light == 1 ? normalize(world - u_light_pos) : u_wl;
}

// The light step at `world` over the reference step, the exponent of the opacity correction.
float light_exponent_at(vec3 world) {
    if (u_point_light == 0) return u_light_exponent;
    return u_light_exponent / max(abs(dot(light_direction(world), u_h)), 1e-6);
}

// Light clip (x, y, w) -> light-buffer coordinate, with the perspective divide.
vec2 light_uv(vec3 clip) {
    return clip.xy / clip.z * 0.5 + 0.5;
}
