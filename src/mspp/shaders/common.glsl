// Volume sampling, transfer function and opacity correction (ALGORITHMS.md §1-2).
// Shared by every pass that samples the volume, so all methods do the same arithmetic.

// Frame block (mspp.frame.FRAME): u_extent, u_value_map, u_masked, u_preintegrate, u_h,
// u_d_step.

layout(binding = BINDING_VOLUME) uniform sampler3D u_volume;  // raw texels, trilinear, clamped
layout(binding = BINDING_LUT) uniform sampler2D u_lut;  // 256 x 1: linear RGB, alpha0
// PREINT_SIZE x 1: the running integrals of tau * colour and of tau (mspp.preintegration)
layout(binding = BINDING_PREINT) uniform sampler2D u_preint;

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

// The texture-coordinate step from a ray's crossing with one slice plane to its crossing with
// the next (planes dot(u_h, x) = d, d advancing by u_d_step), for a ray along `dir` (any
// length).
vec3 plane_step(vec3 dir) {
    return dir / u_extent * (u_d_step / dot(u_h, dir));
}

// The running integrals (W, I) of tau * colour and tau at s (mspp.preintegration).
vec4 preintegral(float s) {
    float x = (s * float(PREINT_SIZE - 1) + 0.5) / float(PREINT_SIZE);
    return textureLod(u_preint, vec2(x, 0.5), 0.0);
}

// Colour and opacity of the sample at t for a step of `exponent` reference steps
// (ALGORITHMS.md §2, §8). With pre-integration: the slab of its ray from t_front to t_back,
// from its plane to the next one (eye and light samples alike), lit by the light at its
// plane: the light buffer before slice k holds the light through the slabs before plane k.
// (A slab centred on its plane, lit at its middle, was tried: a thin diffuse shell's shadow
// came out better, but an opaque surface that begins in the slab's front half was lit after
// its own attenuation and rendered about half as bright as point sampling draws it.)
// The slab's colour and opacity come from the integral table (mspp.preintegration: mean extinction
// (I(sb) - I(sf)) / (sb - sf), opacity 1 - exp(-exponent * mean), extinction-weighted mean
// colour; a slab whose ends differ by less than PREINT_EPSILON is sampled at its mean scalar);
// without: the transfer function at t (on the plane), opacity-corrected. Masked data scale the extinction by
// the slab's mean fraction of finite data; an end without any takes the other end's value.
vec4 classify_slab(vec3 t, vec3 t_front, vec3 t_back, float exponent) {
    if (u_preintegrate == 0) {
        vec4 c = classify(t);
        return vec4(c.rgb, correct_opacity(c.a, exponent));
    }
    vec2 f = sample_sv(t_front);
    vec2 b = sample_sv(t_back);
    if (b.y <= 0.0) b.x = f.x;
    if (f.y <= 0.0) f.x = b.x;
    float ds = b.x - f.x;
    vec4 mid = transfer(0.5 * (f.x + b.x));
    float tau;
    vec3 rgb = mid.rgb;
    if (abs(ds) < PREINT_EPSILON) {
        tau = -log(1.0 - min(mid.a, PREINT_ALPHA_MAX));
    } else {
        vec4 d = preintegral(b.x) - preintegral(f.x);
        tau = d.a / ds;
        if (abs(d.a) > 1e-7) rgb = d.rgb / d.a;
    }
    return vec4(rgb, 1.0 - exp(-exponent * tau * 0.5 * (f.y + b.y)));
}
