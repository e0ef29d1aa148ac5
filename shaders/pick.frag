#version 300 es
// Vitrine's picking fragment shader (web/vitrine.js, Viewer.pick): with mesh.vert, draws each
// instance's number + 1 into an RGBA8 target (24 bits: r low, b high; 0 is nothing), so that the
// pixel under the pointer names the instance whose triangles are there, the nearest one.
precision highp float;
precision highp int;

flat in int v_instance;

out vec4 o_id;

void main()
{
    int id = v_instance + 1;
    o_id = vec4(float(id & 255), float((id >> 8) & 255), float((id >> 16) & 255), 255.0) / 255.0;
}
