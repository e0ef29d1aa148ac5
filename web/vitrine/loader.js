// vitrine/loader.js: what the viewer fetches (manifests, buffers as they stream, textures),
// and the error it reports everything with. Every fetch goes through fetchChecked, so a
// failure says what was being loaded, from where, and the server's own message where it sent
// one. No GL here.

export class VitrineError extends Error {
  constructor(code, message) {
    super(message);
    this.code = code;
  }
}

// What the page shows when there is no WebGL2, saying what to do.
export const NO_WEBGL2 =
  'This viewer needs WebGL2, which this browser does not offer. Use a current Firefox, ' +
  'Chrome, Edge or Safari, and check that hardware acceleration (or WebGL) is enabled in its ' +
  'settings.';

export async function fetchChecked(url, what) {
  let res;
  try {
    res = await fetch(url);
  } catch (e) {
    throw new VitrineError('network', `cannot fetch ${what} ${url}: ${e.message}`);
  }
  if (!res.ok) {
    let message = `${res.status} ${res.statusText}`;
    try {
      const body = await res.json();
      if (body && body.message) message = body.message;
    } catch (e) { /* not JSON: the status says it */ }
    throw new VitrineError(res.status === 404 ? 'not_found' : 'http',
                           `cannot load ${what} ${url}: ${message}`);
  }
  return res;
}

// A glTF 2.0 manifest, parsed.
export async function fetchManifest(url) {
  const res = await fetchChecked(url, 'model');
  let gltf;
  try {
    gltf = await res.json();
  } catch (e) {
    throw new VitrineError('format', `${url} is not a glTF manifest: ${e.message}`);
  }
  if (!gltf.asset || !/^2\./.test(gltf.asset.version || ''))
    throw new VitrineError('format', `${url} is not glTF 2.0`);
  return gltf;
}

// A texture's image as the GPU takes it: not premultiplied, its colours as they are stored.
export async function fetchImage(url) {
  const res = await fetchChecked(url, 'texture');
  return createImageBitmap(await res.blob(), { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
}

// Reads a body of `expected` bytes, handing each piece to onChunk(bytes, offset) as it lands
// (for progress, and to upload it to the GPU while the rest is on its way). Returns the
// number of bytes read; more than expected is an error.
export async function readBody(res, expected, onChunk) {
  const put = (value, at) => {
    if (at + value.length > expected)
      throw new VitrineError('format', `a buffer is longer than its byteLength (${expected})`);
    onChunk(value, at);
    return at + value.length;
  };
  if (!res.body || !res.body.getReader) return put(new Uint8Array(await res.arrayBuffer()), 0);
  const reader = res.body.getReader();
  let at = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) return at;
    try {
      at = put(value, at);
    } catch (e) {
      reader.cancel();
      throw e;
    }
  }
}
