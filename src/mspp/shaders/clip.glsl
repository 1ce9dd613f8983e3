//! requires: SORT_LAST CLIPPING
// Cropping and clip planes (RenderSettings.crop, clip_planes; mspp/clipping.py). Every volume
// sample of every method, eye and light alike, asks clipped() and a sample cut away is skipped:
// neither seen nor attenuating the light, so it casts no shadow. CLIPPING 0 (nothing cropped
// or clipped, ClipRegion.active): compiled out, what the frame block would give (the crop range
// then holds every sample, there is no plane).

// Frame block: u_extent, u_crop_lo and u_crop_hi (the kept box in texture coordinates; a range
// no sample leaves when nothing is cropped), u_clip_count, u_clip[i] = (unit n, d) (world:
// kept where dot(n, x) + d >= 0).

// Sort-last rendering (mspp.mpi; frame block: u_own, u_own_axis): whether the sample whose
// plane point is t (texture coordinates) is this rank's. The ranks' slabs are half-open, so
// each plane point is one rank's; its slab is not cut at the slab's face (a neighbour's
// bricks are resident where it reaches). One process (SORT_LAST 0) owns every sample: the
// test is compiled out of its shaders.
bool owned(vec3 t) {
#if SORT_LAST
    float x = t[u_own_axis];
    return x >= u_own.x && x < u_own.y;
#else
    return true;
#endif
}

bool clipped(vec3 world) {
#if CLIPPING
    vec3 t = world / u_extent + 0.5;
    if (any(lessThan(t, u_crop_lo)) || any(greaterThan(t, u_crop_hi))) return true;
    for (int i = 0; i < u_clip_count; ++i) {
        if (dot(u_clip[i].xyz, world) + u_clip[i].w < 0.0) return true;
    }
#endif
    return false;
}

// The kept box in texture coordinates: the crop within the box.
#if CLIPPING
#define KEPT_LO max(vec3(0.0), u_crop_lo)
#define KEPT_HI min(vec3(1.0), u_crop_hi)
#else
#define KEPT_LO vec3(0.0)
#define KEPT_HI vec3(1.0)
#endif

// Pre-integrated slabs: the part u in [u0, u1] of the segment t + u dt (texture coordinates, u in
// [0, 1]: a slab from its plane to the next) inside the box, the crop box and every clip plane's
// half-space; false when no part is. A slab that begins outside (its plane point before the ray
// enters) keeps its part inside, so the ray's first partial slab is not lost, and one that leaves
// the box reads no data beyond it.
bool kept_segment(vec3 t, vec3 dt, out float u0, out float u1) {
    u0 = 0.0;
    u1 = 1.0;
    vec3 lo = KEPT_LO;
    vec3 hi = KEPT_HI;
    for (int i = 0; i < 3; ++i) {
        if (abs(dt[i]) < 1e-12) {
            if (t[i] < lo[i] || t[i] > hi[i]) return false;
        } else {
            float a = (lo[i] - t[i]) / dt[i];
            float b = (hi[i] - t[i]) / dt[i];
            u0 = max(u0, min(a, b));
            u1 = min(u1, max(a, b));
        }
    }
#if CLIPPING
    vec3 w = (t - 0.5) * u_extent;
    vec3 dw = dt * u_extent;
    for (int i = 0; i < u_clip_count; ++i) {
        float f = dot(u_clip[i].xyz, w) + u_clip[i].w;  // kept where >= 0
        float g = dot(u_clip[i].xyz, dw);
        if (abs(g) < 1e-12) {
            if (f < 0.0) return false;
        } else if (g > 0.0) {
            u0 = max(u0, -f / g);
        } else {
            u1 = min(u1, -f / g);
        }
    }
#endif
    return u0 < u1;
}

// The segment a pre-integrated sample at t classifies: its slab to the next plane in drawing
// order, `step` on (plane_step), and for the first plane drawn (`first`: slice 0) also the
// slab's length before it, where the ray may enter the box before any plane (at most half a
// plane spacing along the normal: no other slab reaches there).
// `origin + u * span` for u in [u0, u1] is its part that is kept (kept_segment).
bool sample_segment(vec3 t, vec3 step, bool first, out vec3 origin, out vec3 span,
                    out float u0, out float u1) {
    origin = first ? t - step : t;
    span = first ? 2.0 * step : step;
    u0 = 0.0;
    u1 = 1.0;
    // most segments lie inside the box with nothing cropped or clipped: no cuts to find
    vec3 lo = KEPT_LO, hi = KEPT_HI;
    vec3 end = origin + span;
    if ((CLIPPING == 0 || u_clip_count == 0) && all(greaterThanEqual(min(origin, end), lo))
        && all(lessThanEqual(max(origin, end), hi)))
        return true;
    return kept_segment(origin, span, u0, u1);
}
