#version 300 es
// toonbake view: the low mesh, de-indexed (three vertices per face, so the
// face index can ride along as a flat attribute: GLSL ES 3.00 has no
// gl_PrimitiveID). Object space throughout; the camera is u_view_matrix/u_projection_matrix.
precision highp float;

in vec3 a_position;
in vec2 a_uv;
in vec3 a_normal;   // the mesh's corner normal (the file's, or computed as preview does)
in float a_face;    // face index (exact in float32 below 2^24)

uniform mat4 u_view_matrix;
uniform mat4 u_projection_matrix;

out vec3 v_position;
out vec2 v_uv;
out vec3 v_normal;
flat out int v_face;

void main() {
    v_position = a_position;
    v_uv = a_uv;
    v_normal = a_normal;
    v_face = int(a_face + 0.5);
    gl_Position = u_projection_matrix * (u_view_matrix * vec4(a_position, 1.0));
}
