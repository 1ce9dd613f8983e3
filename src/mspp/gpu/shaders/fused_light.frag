// Fused MSPP light pass (ALGORITHMS.md §7): one fragment per light texel walks the light ray
// through the group's planes and writes the transmittance before each slice, T_0..T_{n-1},
// packed four per RGBA target, and folds the group into the attenuation A in place.
//! requires: NPACK A_FORMAT BLUR
// BLUR 1 (translucency): the group starts from the blurred attenuation, read from u_T, and
// writes A into the other buffer (bound as u_A); 0: A is read and written in place.

#include "fused_common.glsl"
#if BLUR == 1
#include "disk.glsl"
#endif

uniform mat4 u_inv_light_vp;  // light clip -> world
uniform int u_light_size;
uniform float u_ert;  // early termination: stop attenuating once trans <= 1 - u_ert
layout(A_FORMAT) uniform image2D u_A;  // read and written by this texel only

layout(location = 0) out vec4 T[NPACK];

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec2 ndc = gl_FragCoord.xy / float(u_light_size) * 2.0 - 1.0;
    vec4 o = u_inv_light_vp * vec4(ndc, -1.0, 1.0);
    vec3 origin = o.xyz / o.w;
    vec3 dir = u_wl;
    if (u_point_light == 1) {  // the ray from the light through this texel
        dir = normalize(origin - u_light_pos);
        origin = u_light_pos;
    }
    float exponent = light_exponent_at(origin + dir);
#if BLUR == 1
    float trans = disk(gl_FragCoord.xy);
#else
    float trans = imageLoad(u_A, texel).r;
#endif
    vec4 packs[NPACK];
    for (int p = 0; p < NPACK; ++p) packs[p] = vec4(1.0);
    for (int j = 0; j < u_count; ++j) {
        packs[j >> 2][j & 3] = trans;
        vec3 tex, world;
        if (trans > 1.0 - u_ert && plane_point(origin, dir, j, tex, world) && occupied(tex)) {
            float a = correct_opacity(classify(tex).a, exponent);
            trans *= 1.0 - a;
        }
    }
    for (int p = 0; p < NPACK; ++p) T[p] = packs[p];
    imageStore(u_A, texel, vec4(trans));
}
