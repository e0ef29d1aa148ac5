#version 300 es
// Vitrine's mesh vertex shader: shared by the browser viewer (web/vitrine.js) and the thumbnail
// renderer. Every draw is instanced (one instance for a model placed once): the per-instance
// model matrix and colour override ride in attributes 4-8.
precision highp float;

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_color;    // COLOR_0, or (1,1,1,1) when the mesh has none
layout(location = 4) in vec4 a_model0;   // the instance's model matrix, by columns
layout(location = 5) in vec4 a_model1;
layout(location = 6) in vec4 a_model2;
layout(location = 7) in vec4 a_model3;
layout(location = 8) in vec4 a_tint;     // colour override: rgb, and a = 1 to use it

uniform mat4 u_node;        // the glTF node's world matrix within its model
uniform mat4 u_view;        // scene to view: the viewer's rotation, translation, scale, pivot
uniform mat4 u_projection;
uniform mat3 u_uv_transform; // KHR_texture_transform (identity without)
uniform float u_point_size;

out vec3 v_normal;
out vec3 v_view_position;
out vec2 v_uv;
out vec4 v_color;
out vec4 v_tint;

void main()
{
    mat4 model = mat4(a_model0, a_model1, a_model2, a_model3) * u_node;
    mat4 model_view = u_view * model;
    vec4 p = model_view * vec4(a_position, 1.0);
    v_view_position = p.xyz;
    // Per-axis scales need the inverse transpose to keep normals perpendicular.
    v_normal = transpose(inverse(mat3(model_view))) * a_normal;
    v_uv = (u_uv_transform * vec3(a_uv, 1.0)).xy;
    v_color = a_color;
    v_tint = a_tint;
    gl_Position = u_projection * p;
    gl_PointSize = u_point_size;
}
