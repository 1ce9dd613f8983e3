// Caster map: each light texel keeps the distance from the light of the nearest mesh surface
// (the depth test picks the nearest; occluders.glsl compares against it).

#include "light.glsl"

in vec3 v_world;
out vec4 frag;

void main() {
    frag = vec4(u_point_light == 1 ? length(v_world - u_light_pos) : dot(v_world, u_wl));
}
