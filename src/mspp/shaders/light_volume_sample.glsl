// How eye samples read the light volume (light_volume.glsl) with their slab's own shadow
// (common.glsl, slab_self_shadow): eye.frag and fused_eye.frag.
//! requires: LV_POINT LV_AT_PLANE
// LV_POINT 0 (a directional light): the read point's texture coordinate is affine in the sample
// (u_lv_map, u_lv_d; mspp.lightvolume.eye_map); 1: projected per sample. A define, not a
// uniform: llvmpipe runs both sides of a branch on a uniform, and the projection costs an
// eye pass a third of its time (Engine, 512x512: the eye pass 1.67x the unshadowed one
// projected, 1.22x by the map). LV_AT_PLANE: below (a define for the same reason: the
// view-aligned pass would compute the slab's own shadow and throw it away).

#include "common.glsl"
#include "light_volume.glsl"

// Where an eye sample at `world` on the slice plane dot(u_h, x) = d reads the light volume, and
// the factor of its slab's own shadow. Half-angle slicing (LV_AT_PLANE 1): on the light ray
// through `world`, where it crosses the sample's plane, which is where half-angle's light buffer
// holds the light the sample reads there (the light through the slabs before the plane; the
// slab's own shadow is slab_self_shadow's, as in the other shadowed passes: the same image).
// View-aligned slices (LV_AT_PLANE 0), which the light may run along: at `world` itself, the
// light reaching the slab's extinction, which already holds the slab's own shadow up to there
// (factor 1).
float light_volume_sample(vec3 world, float d, float alpha) {
#if LV_POINT == 0
    vec3 t = (u_lv_map * vec4(world, 1.0)).xyz + u_lv_d * d;  // (u_lv_d 0 off the plane)
    float T = textureLod(u_light_volume, t, 0.0).r;
#if LV_AT_PLANE == 0
    return T;
#else
    // the light step is the same everywhere (light_exponent_at without its point-light side)
    return T * slab_self_shadow(alpha, u_light_exponent / u_eye_exponent);
#endif
#elif LV_AT_PLANE == 0
    return light_volume_T(world);
#else
    vec3 l = light_direction(world);
    vec3 p = world - l * ((dot(u_h, world) - d) / dot(u_h, l));
    return light_volume_T(p) * slab_self_shadow(alpha, light_exponent_at(world) / u_eye_exponent);
#endif
}
