// Bilinear reads of light-space buffers done by hand from textureGather, so that a product of
// several buffers is formed per texel before filtering. Half-angle (one buffer T) and MSPP
// (A * prod (1 - L_j)) then filter the very same per-texel transmittance (ALGORITHMS.md §5).

vec2 bilinear_weights(sampler2D s, vec2 uv) {
    return fract(uv * vec2(textureSize(s, 0)) - 0.5);
}

// textureGather order: x = (0,1), y = (1,1), z = (1,0), w = (0,0).
float bilinear(vec4 g, vec2 f) {
    return mix(mix(g.w, g.z, f.x), mix(g.x, g.y, f.x), f.y);
}
