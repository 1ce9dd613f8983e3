// Empty-space blocks on the GPU (mspp/gpu/occupancy.py, emptyspace.block_min_max): the min and
// max over every block of u_block voxels along axis AXIS, grown by one voxel on each side and
// clamped to the input, as block_min_max computes them. Three dispatches: AXIS 0 reduces x
// reading the volume texture (FIRST 1: its red channel, a masked volume's value x validity),
// then AXIS 1 and AXIS 2 reduce y and z reading the previous dispatch's (min, max) texture.
// An invocation writes one texel of its output grid.
//! requires: AXIS FIRST
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

uniform ivec3 u_in_shape;   // the input's size along x, y, z
uniform ivec3 u_out_shape;  // the output's: u_in_shape with axis AXIS in blocks
uniform int u_block;        // voxels per block edge
uniform sampler3D u_source;
layout(rg32f, binding = 0) writeonly uniform image3D u_result;

#if FIRST
#define SAMPLE(p) vec2(texelFetch(u_source, p, 0).r)
#else
#define SAMPLE(p) texelFetch(u_source, p, 0).rg
#endif

void main() {
    ivec3 at = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(at, u_out_shape))) return;
#if AXIS == 0
    const ivec3 step = ivec3(1, 0, 0);
    int b = at.x, n = u_in_shape.x;
#elif AXIS == 1
    const ivec3 step = ivec3(0, 1, 0);
    int b = at.y, n = u_in_shape.y;
#else
    const ivec3 step = ivec3(0, 0, 1);
    int b = at.z, n = u_in_shape.z;
#endif
    int lo = max(b * u_block - 1, 0);
    int hi = min(b * u_block + u_block, n - 1);
    ivec3 p = at * (ivec3(1) - step) + step * lo;
    vec2 r = SAMPLE(p);  // x: min, y: max
    for (int i = lo + 1; i <= hi; ++i) {
        p += step;
        vec2 v = SAMPLE(p);
        r = vec2(min(r.x, v.x), max(r.y, v.y));
    }
    imageStore(u_result, at, vec4(r, 0.0, 0.0));
}
