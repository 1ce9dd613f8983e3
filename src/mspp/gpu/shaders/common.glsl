// Volume sampling, transfer function and opacity correction (ALGORITHMS.md §1-2).
// Shared by every pass that samples the volume, so all methods do the same arithmetic.

uniform sampler3D u_volume;   // raw texel values, trilinear, clamp to edge
uniform sampler2D u_lut;      // 256 x 1 RGBA32F: linear RGB and reference opacity alpha0
uniform vec2 u_value_map;     // s = texel * x + y maps the value window onto [0, 1]

float sample_s(vec3 t) {
    return clamp(textureLod(u_volume, t, 0.0).r * u_value_map.x + u_value_map.y, 0.0, 1.0);
}

vec4 transfer(float s) {
    // Entry i holds s = i / 255: address texel centres exactly.
    return textureLod(u_lut, vec2((s * 255.0 + 0.5) / 256.0, 0.5), 0.0);
}

// Opacity correction for a step of `exponent` reference steps: 1 - (1 - alpha0)^(d / d0).
float correct_opacity(float alpha0, float exponent) {
    return 1.0 - pow(max(1.0 - alpha0, 0.0), exponent);
}
