#version 430
// The raw moderngl floor's vertex shader (mspp.bench.overhead): one triangle that covers the
// target, made from gl_VertexID alone, so the pass needs no vertex buffer.
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
