// vitrine/program.js: the viewer's two GL programs, mesh.vert with mesh.frag (what is seen)
// and with pick.frag (which instance is under a point, see picking.js), and their uniform
// locations. The shader files are shared with the thumbnail renderer (shaders/).
import { fetchChecked, VitrineError } from './loader.js';

// The three sources, fetched from base (the viewer's shaderBase): [mesh.vert, mesh.frag, pick.frag].
export function fetchShaders(base) {
  const get = async (name) => (await fetchChecked(base + name, 'shader')).text();
  return Promise.all([get('mesh.vert'), get('mesh.frag'), get('pick.frag')]);
}

// Compiles without asking how it went: asking blocks until the driver is done. The status is
// read only when linking fails (see linkPrograms).
function compile(gl, type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  return s;
}

function shaderError(gl, shaders, prog) {
  for (const [s, name] of shaders) {
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS))
      return new VitrineError('shader', `${name}: ${gl.getShaderInfoLog(s)}`);
  }
  return new VitrineError('shader', `linking: ${gl.getProgramInfoLog(prog)}`);
}

// Every active uniform of program p by name: {u_view: location, ...}.
function uniformLocations(gl, p) {
  const u = {}, n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const info = gl.getActiveUniform(p, i);
    u[info.name] = gl.getUniformLocation(p, info.name);
  }
  return u;
}

// Both programs linked from sources (fetchShaders): {program, uniforms, pickProgram,
// pickUniforms}. Throws a VitrineError naming the shader that failed, with the driver's log.
// Nothing is checked while the context is lost (the viewer links again on restore).
export async function linkPrograms(gl, sources) {
  const prog = gl.createProgram(), pickProg = gl.createProgram();
  const vert = compile(gl, gl.VERTEX_SHADER, sources[0]);
  const shaders = [[vert, 'mesh.vert'], [compile(gl, gl.FRAGMENT_SHADER, sources[1]), 'mesh.frag']];
  const pickShaders = [[vert, 'mesh.vert'], [compile(gl, gl.FRAGMENT_SHADER, sources[2]), 'pick.frag']];
  for (const [sh] of shaders) gl.attachShader(prog, sh);
  for (const [sh] of pickShaders) gl.attachShader(pickProg, sh);
  gl.linkProgram(prog);
  gl.linkProgram(pickProg);
  // With KHR_parallel_shader_compile the driver links in the background: wait for it without
  // blocking the page (downloads go on meanwhile) instead of stalling in LINK_STATUS.
  const parallel = gl.getExtension('KHR_parallel_shader_compile');
  if (parallel) {
    for (const p of [prog, pickProg]) {
      while (!gl.getProgramParameter(p, parallel.COMPLETION_STATUS_KHR) && !gl.isContextLost())
        await new Promise((resolve) => setTimeout(resolve, 5));
    }
  }
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS) && !gl.isContextLost())
    throw shaderError(gl, shaders, prog);
  if (!gl.getProgramParameter(pickProg, gl.LINK_STATUS) && !gl.isContextLost())
    throw shaderError(gl, pickShaders, pickProg);
  return { program: prog, uniforms: uniformLocations(gl, prog),
           pickProgram: pickProg, pickUniforms: uniformLocations(gl, pickProg) };
}
