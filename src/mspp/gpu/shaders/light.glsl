// The light at a point (ALGORITHMS.md §1, §4): a directional light travels along u_wl
// everywhere, a point light away from u_light_pos. The light-path length of one slice step is
// dh / |dot(wl(x), h)|, so for a point light it is evaluated per fragment.

uniform int u_point_light;       // 1: point light at u_light_pos; 0: directional along u_wl
uniform vec3 u_light_pos;        // world
uniform vec3 u_wl;               // unit, world: the direction a directional light travels
uniform vec3 u_h;                // unit slice normal
uniform float u_light_exponent;  // directional: light step / reference step; point: dh / d0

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
