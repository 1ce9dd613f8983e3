// Volume sampling, transfer function and opacity correction (ALGORITHMS.md §1-2).
// Shared by every pass that samples the volume, so all methods do the same arithmetic.
//! requires: PREINT BRICKED MASKED
// PREINT 1: samples classify their slabs by the pre-integration table (§8); 0: point samples.
// BRICKED 1: u_volume is a brick atlas read through u_bricks (§9, mspp/bricks.py).
// MASKED 1: the texture's .r is value * validity and .g validity (NaN / Inf voxels are 0,
// mspp.gpu.upload); 0: one channel of values, all valid.
// Defines, not uniforms: llvmpipe runs both sides of a branch on a uniform, so the path not
// taken would cost a frame as much as the one taken (an unmasked frame reading .g of its
// one-channel texture for nothing: 9 % of a point-sampled view-aligned frame at 512x512).

// Frame block (mspp.frame.FRAME): u_extent, u_value_map, u_h, u_d_step.

layout(binding = BINDING_VOLUME) uniform sampler3D u_volume;  // raw texels, trilinear, clamped
layout(binding = BINDING_LUT) uniform sampler2D u_lut;  // 256 x 1: linear RGB, alpha0
// PREINT_SIZE x 2: the running integrals of tau * colour and of tau (mspp.preintegration)
layout(binding = BINDING_PREINT) uniform sampler2D u_preint;

#if BRICKED == 1
// Bricked volumes (mspp/bricks.py): one texel per brick, xyz the offset from a voxel coordinate
// to the atlas voxel coordinate of its brick's slot, w 1 where the brick is resident (0: the
// transfer function makes it and its surroundings empty). Frame block: u_dims, u_brick,
// u_brick_last, u_atlas.
layout(binding = BINDING_BRICKS) uniform sampler3D u_bricks;
#endif

// The raw texels at t: of the texture, or of the brick that holds t in the atlas. Clamping to
// the outermost voxel centres is the unbricked texture's clamp-to-edge, so the brick's one
// voxel of ghost holds every voxel trilinear filtering reads. A brick that is not resident
// reads as data without validity (.g = 0), which contributes no opacity (slab_ends).
vec2 volume_texels(vec3 t) {
#if BRICKED == 0
    return textureLod(u_volume, t, 0.0).rg;
#else
    vec3 v = clamp(t * u_dims, vec3(0.5), u_dims - 0.5);
    vec3 b = min(floor(v / u_brick), u_brick_last);
    vec4 e = texelFetch(u_bricks, ivec3(b), 0);
    if (e.w <= 0.0) return vec2(0.0);
    vec2 r = textureLod(u_volume, (v + e.xyz) / u_atlas, 0.0).rg;
    return MASKED == 1 ? r : vec2(r.r, 1.0);
#endif
}

// s and the fraction of finite data at t. Masked volumes filter value * validity and validity
// and divide, so a NaN never mixes into its neighbours' values.
vec2 sample_sv(vec3 t) {
    vec2 v = volume_texels(t);
    float w = MASKED == 1 || BRICKED == 1 ? v.g : 1.0;
    float texel = MASKED == 1 ? v.r / max(w, 1e-6) : v.r;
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

// The running integrals (W, I) of tau * colour and tau at s (mspp.preintegration, row 0).
vec4 preintegral(float s) {
    float x = (s * float(PREINT_SIZE - 1) + 0.5) / float(PREINT_SIZE);
    return textureLod(u_preint, vec2(x, 0.25), 0.0);
}

// The running integral M of s * tau at s (row 1).
float premoment(float s) {
    float x = (s * float(PREINT_SIZE - 1) + 0.5) / float(PREINT_SIZE);
    return textureLod(u_preint, vec2(x, 0.75), 0.0).r;
}

// Colour and opacity of the sample at t for a step of `exponent` reference steps
// (ALGORITHMS.md §2, §8). With pre-integration: the slab of its ray from t_front to t_back,
// from its plane to the next one (eye and light samples alike); the light buffer before slice k
// holds the light through the slabs before plane k. The slab's colour and opacity come from the
// integral table (mspp.preintegration: mean extinction (I(sb) - I(sf)) / (sb - sf), opacity
// 1 - exp(-exponent * mean), extinction-weighted mean colour; a slab whose ends differ by less
// than PREINT_EPSILON is sampled at its mean scalar); `centre` is the fraction of the slab where
// its extinction lies (mspp.preintegration.centroid), where the eye samples look up their light:
// with `moment`, from each half's extinction-weighted mean scalar (the moment table, two more
// reads a half); without, each half's extinction taken at its middle and the halves weighted by
// their opacities (no reads: what the light volume's eye samples take, docs/illumination.md).
// Without: the transfer function at t (on the plane), opacity-corrected, centre 0. Masked data
// scale the extinction by the slab's mean fraction of finite data; an end without any takes the
// other end's value.
vec4 slab_ends(vec2 f, vec2 b, float exponent, bool moment, out float centre) {
    if (b.y <= 0.0) b.x = f.x;
    if (f.y <= 0.0) f.x = b.x;
    float ds = b.x - f.x;
    vec4 mid = transfer(0.5 * (f.x + b.x));
    float tau;
    vec3 rgb = mid.rgb;
    centre = 0.5;
    if (abs(ds) < PREINT_EPSILON) {
        tau = -log(1.0 - min(mid.a, PREINT_ALPHA_MAX));
    } else {
        vec4 d = preintegral(b.x) - preintegral(f.x);
        tau = d.a / ds;
        if (abs(d.a) > 1e-7) {
            rgb = d.rgb / d.a;
        }
        if (moment && abs(d.a) > 1e-7) {
            float mean_s = (premoment(b.x) - premoment(f.x)) / d.a;
            centre = clamp((mean_s - f.x) / ds, 0.0, 1.0);
        }
    }
    return vec4(rgb, 1.0 - exp(-exponent * tau * 0.5 * (f.y + b.y)));
}

vec4 classify_slab(vec3 t, vec3 t_front, vec3 t_back, float exponent, bool moment,
                   out float centre) {
#if PREINT == 0
    centre = 0.0;
    vec4 c = classify(t);
    return vec4(c.rgb, correct_opacity(c.a, exponent));
#else
    vec2 f = sample_sv(t_front);
    vec2 m = sample_sv(0.5 * (t_front + t_back));
    vec2 b = sample_sv(t_back);
    float c1, c2;
    vec4 p = slab_ends(f, m, 0.5 * exponent, moment, c1);
    vec4 q = slab_ends(m, b, 0.5 * exponent, moment, c2);
    float a = 1.0 - (1.0 - p.a) * (1.0 - q.a);
    centre = 0.5;
    if (a <= 0.0) return vec4(p.rgb, 0.0);
    float wq = (1.0 - p.a) * q.a;
    centre = (p.a * 0.5 * c1 + wq * (0.5 + 0.5 * c2)) / max(p.a + wq, 1e-20);
    return vec4((p.rgb * p.a + q.rgb * wq) / a, a);
#endif
}

vec4 classify_slab(vec3 t, vec3 t_front, vec3 t_back, float exponent, out float centre) {
    return classify_slab(t, t_front, t_back, exponent, true, centre);
}

vec4 classify_slab(vec3 t, vec3 t_front, vec3 t_back, float exponent) {
    float centre;
    return classify_slab(t, t_front, t_back, exponent, false, centre);
}

// With pre-integration and shadows, the light at a slab's plane lights its whole slab, while
// the slab's own material shades its back part from the light (a thin shell otherwise shows too
// bright at few slices). For a slab of one extinction that the eye crosses over an optical depth
// tau_e and the light over tau_l = ratio * tau_e (the light step over the eye step), the light
// it scatters towards the eye is T (tau_e / (tau_e + tau_l)) (1 - exp(-(tau_e + tau_l))) instead
// of T * alpha: this is that factor over alpha (1 without pre-integration, which takes the light
// of the sample's plane as the paper does; -> 1 as the slab thins, so many slices agree).
float slab_self_shadow(float alpha, float ratio) {
#if PREINT == 0
    return 1.0;
#else
    if (alpha <= 0.0) return 1.0;
    float tau_e = -log(1.0 - alpha);
    float tau = tau_e * (1.0 + ratio);
    if (tau < 1e-4) return 1.0 - 0.5 * tau_e * ratio;
    return (1.0 - exp(-tau)) / ((1.0 + ratio) * alpha);
#endif
}
