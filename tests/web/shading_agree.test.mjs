// web/vitrine/gltf.js and libvitrine's vitrine/shading.h give a material the same specular
// terms: the C side's results for a fixed table of materials (tests/unit/shading_dump, its path
// in VITRINE_SHADING_DUMP: meson sets it) against legacyShading (the viewer's fallback for
// documents without extras.vitrine) and shadingOf (reading what vt_shading_add wrote). They are
// compared as the shaders take them, 32-bit floats, and must be equal.
import test from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { legacyShading, shadingOf } from '../../web/vitrine/gltf.js';

const DUMP = process.env.VITRINE_SHADING_DUMP;
const SKIP = DUMP ? false : 'VITRINE_SHADING_DUMP is unset: run through meson (meson test --suite web)';
const f32 = (s) => [...s.specular, s.shininess].map(Math.fround);
const cases = () => JSON.parse(execFileSync(DUMP, { encoding: 'utf8' })).cases;

test('legacyShading resolves what vt_shading_read resolves', { skip: SKIP }, () => {
  const all = cases();
  assert.ok(all.length >= 10);
  const bad = all.filter((c) => f32(legacyShading(c.material)).some((x, i) => x !== Math.fround(c.read[i])))
                 .map((c) => `${JSON.stringify(c.material)}:\n  C  ${c.read}\n  JS ${f32(legacyShading(c.material))}`);
  assert.equal(bad.length, 0, bad.join('\n'));
});

test('shadingOf reads the converter\'s extras.vitrine, and they are the floats legacyShading gives',
     { skip: SKIP }, () => {
  for (const c of cases()) {
    const vx = c.written.extras.vitrine;
    assert.deepEqual(Object.keys(vx).sort(), ['shininess', 'specular']);
    // Written as 32-bit floats (printed to 15 digits, so a double within a unit in the last
    // place of one): the floats the fallback gives, exactly.
    const read = shadingOf(c.written);
    assert.deepEqual([...read.specular, read.shininess], [...vx.specular, vx.shininess]);
    assert.deepEqual(f32(read), f32(legacyShading(c.material)), JSON.stringify(c.material));
  }
});
