#version 300 es
// Vitrine's mesh vertex shader: shared by the browser viewer (web/vitrine.js) and the thumbnail
// renderer.
//
// Instance data lives in a float texture, u_instances: 5 RGBA32F texels an instance (the
// columns of its model matrix, the glTF node's transform included, then its colour override:
// rgb, and a = 1 to use it), INSTANCES_PER_ROW instances a row. Two kinds of draw read it:
//  - instanced (u_batch_vertices = 0): instance u_instance_base + gl_InstanceID;
//  - a batch (u_batch_vertices = V > 0): one non-instanced draw of buffers that hold copy k of
//    a small primitive's V vertices at indices [kV, (k + 1)V), instance u_instance_base + k.
//    Renderers that run each instance of an instanced draw as a draw of its own (SwiftShader,
//    and GPUs with meshes too small to fill a wave) draw many copies of a small mesh faster so.
precision highp float;
precision highp int;
precision highp sampler2D;

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_color;    // COLOR_0, or (1,1,1,1) when the mesh has none

const int INSTANCES_PER_ROW = 400;       // 2,000 texels: WebGL 2 guarantees 2,048
uniform sampler2D u_instances;
uniform int u_instance_base;
uniform int u_batch_vertices;
uniform mat4 u_view;        // scene to view: the viewer's rotation, translation, scale, pivot
uniform mat3 u_view_normal; // the inverse transpose of u_view's upper 3x3
uniform mat4 u_projection;
uniform mat3 u_uv_transform; // KHR_texture_transform (identity without)
uniform float u_point_size;

out vec3 v_normal;
out vec3 v_view_position;
out vec2 v_uv;
out vec4 v_color;
out vec4 v_tint;
flat out int v_instance; // for pick.frag

void main()
{
    int id = u_instance_base + (u_batch_vertices > 0 ? gl_VertexID / u_batch_vertices : gl_InstanceID);
    ivec2 at = ivec2(id % INSTANCES_PER_ROW * 5, id / INSTANCES_PER_ROW);
    mat4 model = mat4(texelFetch(u_instances, at, 0), texelFetch(u_instances, at + ivec2(1, 0), 0),
                      texelFetch(u_instances, at + ivec2(2, 0), 0), texelFetch(u_instances, at + ivec2(3, 0), 0));
    v_tint = texelFetch(u_instances, at + ivec2(4, 0), 0);
    v_instance = id;
    vec4 p = u_view * (model * vec4(a_position, 1.0));
    v_view_position = p.xyz;
    // Normals go by the inverse transpose (per-axis scales): the model's as its cofactor
    // matrix (det times the inverse transpose; the sign keeps mirrored instances' normals
    // pointing out, the length is normalised per pixel), the view's as a uniform.
    mat3 m = mat3(model);
    mat3 cofactor = mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1]));
    float det = dot(m[0], cofactor[0]);
    v_normal = u_view_normal * (cofactor * a_normal) * (det < 0.0 ? -1.0 : 1.0);
    v_uv = (u_uv_transform * vec3(a_uv, 1.0)).xy;
    v_color = a_color;
    gl_Position = u_projection * p;
    gl_PointSize = u_point_size;
}
