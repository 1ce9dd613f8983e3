// Shared by the fused MSPP passes (ALGORITHMS.md §7): ray / slice-plane intersections, the
// box test, and empty-space skipping. A fragment walks one ray through the group's planes
// dot(u_h, x) = u_d_first + j * u_d_step, j = 0 .. u_count - 1, in processing order.
//! requires: ESS

#include "common.glsl"
#include "light.glsl"

uniform float u_d_first;
uniform float u_d_step;
uniform int u_count;
#if ESS == 1
uniform sampler3D u_occupancy;  // coarse blocks: 1 where the transfer function can be non-zero
uniform vec3 u_occ_scale;       // texture coordinate -> block-grid coordinate
#endif

// Texture coordinate of the ray's crossing with plane j; false when it is outside the box.
bool plane_point(vec3 origin, vec3 dir, int j, out vec3 tex, out vec3 world) {
    float d = u_d_first + float(j) * u_d_step;
    float t = (d - dot(u_h, origin)) / dot(u_h, dir);
    world = origin + t * dir;
    tex = world / u_extent + 0.5;
    return all(greaterThanEqual(tex, vec3(0.0))) && all(lessThanEqual(tex, vec3(1.0)));
}

bool occupied(vec3 tex) {
#if ESS == 1
    return textureLod(u_occupancy, tex * u_occ_scale, 0.0).r > 0.0;
#else
    return true;
#endif
}
