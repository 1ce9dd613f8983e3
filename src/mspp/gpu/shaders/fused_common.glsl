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
uniform sampler3D u_occupancy;  // coarse blocks, 1 where the transfer function can be
                                // non-zero, grown by one block (emptyspace.dilate)
uniform vec3 u_occ_scale;       // texture coordinate -> block-grid coordinate
uniform vec3 u_occ_blocks;      // texture coordinate -> voxels / BLOCK
#endif

// Texture coordinate of the ray's crossing with plane j; false when it is outside the box.
bool plane_point(vec3 origin, vec3 dir, int j, out vec3 tex, out vec3 world) {
    float d = u_d_first + float(j) * u_d_step;
    float t = (d - dot(u_h, origin)) / dot(u_h, dir);
    world = origin + t * dir;
    tex = world / u_extent + 0.5;
    return all(greaterThanEqual(tex, vec3(0.0))) && all(lessThanEqual(tex, vec3(1.0)));
}

// How many consecutive planes from one sample one lookup of the grown grid answers for, on a
// ray whose texture coordinate moves by `dtex` from plane to plane: the samples j .. j+s-1
// stay less than one block (per axis) from sample j, so they lie in its block or one touching
// it, and an empty grown cell there means all s are empty.
int occupancy_stride(vec3 dtex) {
#if ESS == 1
    vec3 b = abs(dtex) * u_occ_blocks;  // blocks per plane step
    float m = max(max(b.x, b.y), b.z);
    return m > 0.0 ? int(clamp(0.999 / m, 0.0, 63.0)) + 1 : 64;
#else
    return 64;
#endif
}

// Whether the samples answered for by a lookup at `tex` (occupancy_stride) may be non-empty.
bool occupied_near(vec3 tex) {
#if ESS == 1
    return textureLod(u_occupancy, tex * u_occ_scale, 0.0).r > 0.0;
#else
    return true;
#endif
}

// The texture-coordinate step between consecutive planes along the ray (origin, dir).
vec3 plane_step(vec3 dir) {
    return dir / u_extent * (u_d_step / dot(u_h, dir));
}
