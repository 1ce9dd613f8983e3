// Volume sampling, transfer function and opacity correction (ALGORITHMS.md §1-2).
// Shared by every pass that samples the volume, so all methods do the same arithmetic.

// Frame block (mspp.frame.FRAME): u_extent, u_value_map, u_masked.

layout(binding = BINDING_VOLUME) uniform sampler3D u_volume;  // raw texels, trilinear, clamped
layout(binding = BINDING_LUT) uniform sampler2D u_lut;  // 256 x 1: linear RGB, alpha0

// s and the fraction of finite data at t. Masked volumes filter value * validity and validity
// and divide, so a NaN never mixes into its neighbours' values.
vec2 sample_sv(vec3 t) {
    vec2 v = textureLod(u_volume, t, 0.0).rg;
    float w = u_masked == 1 ? v.g : 1.0;
    float texel = u_masked == 1 ? v.r / max(w, 1e-6) : v.r;
    return vec2(clamp(texel * u_value_map.x + u_value_map.y, 0.0, 1.0), w);
}

float sample_s(vec3 t) {
    return sample_sv(t).x;
}

vec4 transfer(float s) {
    // Entry i holds s = i / 255: address texel centres exactly.
    return textureLod(u_lut, vec2((s * 255.0 + 0.5) / 256.0, 0.5), 0.0);
}

// The transfer function at t, with the opacity of masked (non-finite) data taken out.
vec4 classify(vec3 t) {
    vec2 sv = sample_sv(t);
    vec4 c = transfer(sv.x);
    c.a *= sv.y;
    return c;
}

// Whether texture coordinate t lies in the box (faces included): the samples a ray takes are
// its crossings with the slice planes that pass this test (fused MSPP tests them directly,
// the slice passes discard the fragments of their slightly grown polygons that fail it).
bool inside_box(vec3 t) {
    return all(greaterThanEqual(t, vec3(0.0))) && all(lessThanEqual(t, vec3(1.0)));
}

// Opacity correction for a step of `exponent` reference steps: 1 - (1 - alpha0)^(d / d0).
float correct_opacity(float alpha0, float exponent) {
    return 1.0 - pow(max(1.0 - alpha0, 0.0), exponent);
}
