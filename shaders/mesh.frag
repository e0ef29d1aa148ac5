#version 300 es
// Vitrine's mesh fragment shader (browser viewer and thumbnails alike).
//
// Lighting model: Blinn-Phong from the MTL values the converter keeps in each material's
// extras (Kd, Ks, Ns, d, Ke), the model OBJ authors chose; materials without them use the glTF
// base colour with a specular colour and exponent derived from metallic and roughness. Light:
// ambient plus one directional light, both in view space. Ambient light multiplies the diffuse
// colour (texture included): MTL files often say Ka 0 0 0, which would leave the unlit side
// black. Double-sided faces are lit from the side that faces the viewer.
precision highp float;

in vec3 v_normal;
in vec3 v_view_position;
in vec2 v_uv;
in vec4 v_color;
in vec4 v_tint;

uniform vec4 u_diffuse;       // Kd and d (opacity)
uniform vec3 u_specular;      // Ks
uniform float u_shininess;    // Ns
uniform vec3 u_emissive;      // Ke
uniform bool u_has_texture;
uniform sampler2D u_texture;  // map_Kd
uniform bool u_has_normals;   // false for lines and points: drawn unlit
uniform bool u_lighting;
uniform vec3 u_ambient_light;
uniform vec3 u_light_color;
uniform vec3 u_light_direction; // towards the light, view space
uniform float u_alpha_cutoff;   // alphaMode MASK; negative: none

out vec4 o_color;

void main()
{
    vec4 base = u_diffuse * v_color;
    if (v_tint.a > 0.5)
        base.rgb = v_tint.rgb;
    else if (u_has_texture)
        base *= texture(u_texture, v_uv);
    if (u_alpha_cutoff >= 0.0 && base.a < u_alpha_cutoff)
        discard;
    vec3 color = base.rgb;
    if (u_lighting && u_has_normals) {
        vec3 n = normalize(v_normal);
        if (!gl_FrontFacing)
            n = -n;
        vec3 l = normalize(u_light_direction);
        vec3 v = normalize(-v_view_position);
        vec3 h = normalize(l + v);
        float nl = max(dot(n, l), 0.0);
        float spec = nl > 0.0 ? pow(max(dot(n, h), 0.0), max(u_shininess, 1.0)) : 0.0;
        color = u_ambient_light * base.rgb + u_light_color * (base.rgb * nl + u_specular * spec);
    }
    o_color = vec4(color + u_emissive, base.a);
}
