// Attenuation pass (MSPP, ALGORITHMS.md §5): A <- A * prod_j (1 - L_j), by multiplicative
// blending onto A, one fragment per light texel.
//! requires: N_LIGHT

layout(binding = BINDING_L0) uniform sampler2D u_L[N_LIGHT];
out vec4 frag;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float t = 1.0;
    for (int j = 0; j < N_LIGHT; ++j) {
        t *= 1.0 - texelFetch(u_L[j], p, 0).r;
    }
    frag = vec4(t);
}
