#version 430
// The raw moderngl floor's fragment shader: read the other target's texel and scale it by the
// uniform set for this pass, so every pass depends on the texture bound and the uniform set.
uniform sampler2D u_source;
uniform float u_gain;
out vec4 f_color;

void main() {
    f_color = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0) * u_gain;
}
