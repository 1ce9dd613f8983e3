// The light volume (mspp/lightvolume.py): the transmittance of the light on its way to a point,
// built once by fused MSPP light passes along the light and read trilinear by every eye sample
// until the light, the transfer function or the volume changes. Layer k holds the light that
// crossed everything before plane k of the build (planes perpendicular to the light; a point
// light's perpendicular to its central ray), each layer a grid over the light's rays, texel
// (i, j) the ray through light-clip texel centre (i, j), as a light buffer's.
// Frame block: u_lv_vp (world -> the layers' light clip), u_lv_plane and u_lv_offset (world
// -> layer texture coordinate, affine), u_h (the frame's slice normal).

#include "light.glsl"

layout(binding = BINDING_LIGHT_VOLUME) uniform sampler3D u_light_volume;

// The transmittance at `world`, at its light volume texture coordinate: the light-clip position
// of its ray, and its offset along the planes. Along the planes the read clamps: before the
// first plane the light is whole, beyond the last it is what left the volume.
// Beside the layers' grid (a surface outside the light's cover, or behind a point light) no
// light ray through the volume reaches the point: T = 1.
float light_volume_T(vec3 world) {
    vec4 c = u_lv_vp * vec4(world, 1.0);
    if (c.w <= 0.0) return 1.0;
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    vec3 t = vec3(uv, dot(u_lv_plane, world) + u_lv_offset);
    return textureLod(u_light_volume, t, 0.0).r;
}
