// Slice groups (ALGORITHMS.md §5, §7): the slices are processed in groups of u_group_size
// consecutive planes (the last group may be short), plane k at offset u_d0 + k * u_d_step
// along u_h. A pass learns its group from its vertices (in_slice, in_group, or gl_VertexID / 3
// of a full-screen pass drawn from vertex 3 * group), so it needs no uniform of its own.

int group_first(int group) {
    return group * u_group_size;
}

int group_count(int group) {
    return min(u_group_size, u_slice_count - group * u_group_size);
}

float plane_offset(int k) {
    return u_d0 + float(k) * u_d_step;
}
