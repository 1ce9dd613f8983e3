// Shared by the fused MSPP passes (ALGORITHMS.md §7): ray / slice-plane intersections, the
// box test, and empty-space skipping. A fragment of group g walks one ray through the group's
// planes dot(u_h, x) = plane_offset(first + j), j = 0 .. count - 1, in processing order
// (first = group_first(g), count = group_count(g); groups.glsl).
//! requires: ESS
// Frame block: u_occ_scale (texture coordinate -> block-grid coordinate), u_occ_blocks
// (texture coordinate -> voxels / block edge).

#include "common.glsl"
#include "light.glsl"
#include "groups.glsl"
#include "clip.glsl"

#if ESS == 1
// coarse blocks, 1 where the transfer function can be non-zero, grown by one block
// (emptyspace.dilate)
layout(binding = BINDING_OCCUPANCY) uniform sampler3D u_occupancy;
#endif

// Texture coordinate of the ray's crossing with plane k; false when it is outside the box or
// cropped or clipped away (clip.glsl): both passes skip such a sample, before the occupancy
// lookup and the termination tests, as they skip one outside the box.
bool plane_point(vec3 origin, vec3 dir, int k, out vec3 tex, out vec3 world) {
    float d = plane_offset(k);
    float t = (d - dot(u_h, origin)) / dot(u_h, dir);
    world = origin + t * dir;
    tex = world / u_extent + 0.5;
    return inside_box(tex) && !clipped(world) && owned(tex);
}

// The sample of plane k and, pre-integrated, the part `origin + u * span`, u in [u0, u1], of
// its segment (clip.glsl, sample_segment: the slab to the next plane, `dtex` on, and for the
// first plane drawn, `first`, the slab's length before it too) inside what is kept: a plane
// point outside the box whose slab reaches in is a sample too, as in the slice passes.
// Point-sampled: plane_point, the plane point itself.
bool plane_slab(vec3 origin, vec3 dir, int k, vec3 dtex, bool first, out vec3 tex,
                out vec3 world, out vec3 seg, out vec3 span, out float u0, out float u1) {
    float d = plane_offset(k);
    float t = (d - dot(u_h, origin)) / dot(u_h, dir);
    world = origin + t * dir;
    tex = world / u_extent + 0.5;
    seg = tex;
    span = dtex;
    u0 = 0.0;
    u1 = 1.0;
#if PREINT == 0
    return inside_box(tex) && !clipped(world) && owned(tex);
#else
    return owned(tex) && sample_segment(tex, dtex, first, seg, span, u0, u1);
#endif
}

// How many consecutive planes from one sample one lookup of the grown grid answers for, on a
// ray whose texture coordinate moves by `dtex` from plane to plane: the samples j .. j+s-1
// stay less than one block (per axis) from sample j, so they lie in its block or one touching
// it, and an empty grown cell there means all s are empty (with pre-integration, their slabs:
// j .. j+s; a step of a block or more per plane is beyond what one lookup answers for even
// then).
int occupancy_stride(vec3 dtex) {
#if ESS == 1
    vec3 b = abs(dtex) * u_occ_blocks;  // blocks per plane step
    float m = max(max(b.x, b.y), b.z);
    if (m <= 0.0) return MAX_SLICES_PER_PASS;
    int s = int(clamp(0.999 / m, 0.0, float(MAX_SLICES_PER_PASS - 1))) + 1;
    // a pre-integrated sample reads one plane further: j .. j+s must stay within the reach
#if PREINT == 1
    return max(s - 1, 1);
#else
    return s;
#endif
#else
    return MAX_SLICES_PER_PASS;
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

