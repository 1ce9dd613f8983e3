// Cropping and clip planes (RenderSettings.crop, clip_planes; mspp/clipping.py). Every volume
// sample of every method, eye and light alike, asks clipped() and a sample cut away is skipped:
// neither seen nor attenuating the light, so it casts no shadow.

// Frame block: u_extent, u_crop_lo and u_crop_hi (the kept box in texture coordinates; a range
// no sample leaves when nothing is cropped), u_clip_count, u_clip[i] = (unit n, d) (world:
// kept where dot(n, x) + d >= 0).

bool clipped(vec3 world) {
    vec3 t = world / u_extent + 0.5;
    if (any(lessThan(t, u_crop_lo)) || any(greaterThan(t, u_crop_hi))) return true;
    for (int i = 0; i < u_clip_count; ++i) {
        if (dot(u_clip[i].xyz, world) + u_clip[i].w < 0.0) return true;
    }
    return false;
}
