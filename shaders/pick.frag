#version 300 es
// Vitrine's picking fragment shader (web/vitrine.js, Viewer.pick): with mesh.vert, draws each
// instance's number + 1 into an RGBA8 target (24 bits: r low, b high; 0 is nothing), so that the
// pixel under the pointer names the instance whose triangles are there, the nearest one. An
// alphaMode MASK material's cut-away parts are cut away here too, as mesh.frag cuts them.
precision highp float;
precision highp int;

flat in int v_instance;
in vec2 v_uv;
in vec4 v_color;
in vec4 v_tint;

uniform vec4 u_diffuse;
uniform bool u_has_texture;
uniform sampler2D u_texture;
uniform float u_alpha_cutoff; // negative: none

out vec4 o_id;

void main()
{
    if (u_alpha_cutoff >= 0.0) {
        float a = u_diffuse.a * v_color.a;
        if (v_tint.a <= 0.5 && u_has_texture)
            a *= texture(u_texture, v_uv).a;
        if (a < u_alpha_cutoff)
            discard;
    }
    int id = v_instance + 1;
    o_id = vec4(float(id & 255), float((id >> 8) & 255), float((id >> 16) & 255), 255.0) / 255.0;
}
