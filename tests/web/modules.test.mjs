// The library's module graph, as a browser would walk it from /vitrine.js: every module of
// web/vitrine/ imported by vitrine.js itself (found after one round trip, no deeper waterfall),
// every import resolving to a file, no cycle, and no library module importing a page script.
// The public API is what vitrine.js documents at its top.
import test from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const WEB = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..', 'web');
const LIBRARY = ['vitrine.js', 'math.js', ...fs.readdirSync(path.join(WEB, 'vitrine')).filter((f) => f.endsWith('.js'))
  .map((f) => `vitrine/${f}`)];

// The static imports of a module (import ... from, import '...', export ... from), as paths
// under web/.
function importsOf(name) {
  const text = fs.readFileSync(path.join(WEB, name), 'utf8');
  const re = /^\s*(?:import\s+(?:[\w*{}\s,]+\s+from\s+)?|export\s+[\w*{}\s,]+\s+from\s+)['"]([^'"]+)['"]/gm;
  const specs = [...text.matchAll(re)].map((m) => m[1]);
  return specs.map((s) => (s.startsWith('/') ? s.slice(1) : path.posix.join(path.posix.dirname(name), s)));
}

test('vitrine.js imports every library module itself', () => {
  const direct = new Set(importsOf('vitrine.js'));
  for (const m of LIBRARY.filter((n) => n !== 'vitrine.js')) assert.ok(direct.has(m), `vitrine.js does not import ${m}`);
});

test('every import resolves to a library file; none is a page script; no cycle', () => {
  const state = new Map(); // module -> 'open' | 'done'
  const visit = (m, trail) => {
    if (state.get(m) === 'done') return;
    assert.notEqual(state.get(m), 'open', `import cycle: ${[...trail, m].join(' -> ')}`);
    state.set(m, 'open');
    for (const d of importsOf(m)) {
      assert.ok(LIBRARY.includes(d), `${m} imports ${d}, which is not a library module (web/vitrine/, math.js)`);
      assert.ok(fs.existsSync(path.join(WEB, d)), `${m} imports ${d}, which does not exist`);
      visit(d, [...trail, m]);
    }
    state.set(m, 'done');
  };
  visit('vitrine.js', []);
  // and each library module is reached
  assert.deepEqual([...state.keys()].sort(), [...LIBRARY].sort());
});

test('the public API: Viewer, Model, VitrineError, NO_WEBGL2 and nothing else', async () => {
  const api = await import(path.join(WEB, 'vitrine.js'));
  assert.deepEqual(Object.keys(api).sort(), ['Model', 'NO_WEBGL2', 'Viewer', 'VitrineError']);
  assert.ok(new api.VitrineError('argument', 'x') instanceof Error);
  assert.equal(new api.VitrineError('argument', 'x').code, 'argument');
  for (const method of ['load', 'rotate', 'translate', 'scale', 'setPivot', 'setLighting', 'setAmbientLight',
                        'setDirectionalLight', 'setBackground', 'setTextureFilter', 'frame', 'reset',
                        'getCamera', 'setCamera', 'pick', 'screenshot'])
    assert.equal(typeof api.Viewer.prototype[method], 'function', `viewer.${method}`);
  for (const method of ['setVisible', 'setPosition', 'setRotation', 'setQuaternion', 'setScale', 'setColor',
                        'setTexture', 'setTextureFilter', 'setNodeVisible', 'setPickable'])
    assert.equal(typeof api.Model.prototype[method], 'function', `model.${method}`);
});
