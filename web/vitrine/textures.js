// vitrine/textures.js: textures with mipmaps, their samplers (from the glTF sampler), and the
// texture filters a viewer or a model can be set to.
import { VitrineError } from './loader.js';

export function checkFilter(mode) {
  if (!['nearest', 'bilinear', 'trilinear', 'anisotropic'].includes(mode))
    throw new VitrineError('argument', `texture filter '${mode}': use nearest, bilinear, ` +
                           'trilinear or anisotropic');
}

// A sampler for the glTF sampler s ({} for its defaults).
export function makeSampler(gl, s) {
  const sm = gl.createSampler();
  gl.samplerParameteri(sm, gl.TEXTURE_MAG_FILTER, s.magFilter || gl.LINEAR);
  gl.samplerParameteri(sm, gl.TEXTURE_MIN_FILTER, s.minFilter || gl.LINEAR_MIPMAP_LINEAR);
  gl.samplerParameteri(sm, gl.TEXTURE_WRAP_S, s.wrapS || gl.REPEAT);
  gl.samplerParameteri(sm, gl.TEXTURE_WRAP_T, s.wrapT || gl.REPEAT);
  return sm;
}

// A texture with mipmaps and a sampler for the glTF sampler s (defaults when absent):
// {tex, image (kept to make it again after a lost context), sampler}.
export function makeTexture(gl, image, s = {}) {
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, image);
  gl.generateMipmap(gl.TEXTURE_2D);
  return { tex, image, sampler: makeSampler(gl, s) };
}

export function deleteTexture(gl, t) {
  gl.deleteTexture(t.tex);
  gl.deleteSampler(t.sampler);
}

// Sets a sampler to a filter mode (checkFilter); anisotropy is EXT_texture_filter_anisotropic
// or null.
export function applyFilter(gl, anisotropy, sampler, mode) {
  const [min, mag] = { nearest: [gl.NEAREST, gl.NEAREST], bilinear: [gl.LINEAR, gl.LINEAR],
                       trilinear: [gl.LINEAR_MIPMAP_LINEAR, gl.LINEAR],
                       anisotropic: [gl.LINEAR_MIPMAP_LINEAR, gl.LINEAR] }[mode];
  gl.samplerParameteri(sampler, gl.TEXTURE_MIN_FILTER, min);
  gl.samplerParameteri(sampler, gl.TEXTURE_MAG_FILTER, mag);
  if (anisotropy) {
    const max = mode === 'anisotropic'
      ? gl.getParameter(anisotropy.MAX_TEXTURE_MAX_ANISOTROPY_EXT) : 1;
    gl.samplerParameterf(sampler, anisotropy.TEXTURE_MAX_ANISOTROPY_EXT, max);
  }
}
