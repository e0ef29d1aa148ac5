// web/gallery-files.js: which files an upload sends, under which names. Files are stand-ins
// ({name, webkitRelativePath}); a drop gives FileSystemEntry-like objects whose readEntries
// answers in batches, as browsers do.
import test from 'node:test';
import assert from 'node:assert/strict';
import { fromDrop, fromFileList, fromFolderInput } from '../../web/gallery-files.js';

const file = (name, rel = '') => ({ name, webkitRelativePath: rel });
const names = (list) => list.map((e) => e.name);

test('files picked one by one keep their names; OS leftovers are skipped', () => {
  const picked = [file('chair.obj'), file('chair.mtl'), file('.DS_Store'), file('Thumbs.db'),
                  file('desktop.ini'), file('wood.png')];
  const out = fromFileList(picked);
  assert.deepEqual(names(out), ['chair.obj', 'chair.mtl', 'wood.png']);
  assert.equal(out[2].file, picked[5]); // the File itself is sent
});

test('a picked folder sends its files relative to it, subfolders kept', () => {
  const out = fromFolderInput([
    file('chair.obj', 'chair/chair.obj'), file('wood.png', 'chair/tex/wood.png'),
    file('x.png', 'chair/__MACOSX/x.png'), file('.hidden', 'chair/tex/.hidden'),
    file('loose.obj'), // no relative path: its name
  ]);
  assert.deepEqual(names(out), ['chair.obj', 'tex/wood.png', 'loose.obj']);
});

test('junk is matched by whole path parts, not by substrings', () => {
  const out = fromFolderInput([file('a', 'm/my.thumbs.db.png'), file('b', 'm/__MACOSX2/b.png'),
                               file('c', 'm/sub/.git/c')]);
  assert.deepEqual(names(out), ['my.thumbs.db.png', '__MACOSX2/b.png']);
});

// A dropped tree: {name: File-like | {children}}; readEntries hands out `batch` entries a call.
function entry(name, node, batch = 2) {
  if (!node.children) return { isFile: true, isDirectory: false, name, file: (ok) => ok({ name, node }) };
  const kids = Object.entries(node.children).map(([n, c]) => entry(n, c, batch));
  return {
    isFile: false, isDirectory: true, name,
    createReader() {
      let at = 0;
      return { readEntries: (ok) => setTimeout(() => { ok(kids.slice(at, at + batch)); at += batch; }) };
    },
  };
}
const dropOf = (entries, files = []) => ({
  items: entries.map((e) => ({ kind: 'file', webkitGetAsEntry: () => e })), files,
});

test('one dropped folder: every file beneath it (all batches), named relative to it', async () => {
  const tree = { children: { 'chair.obj': {}, 'chair.mtl': {}, '.DS_Store': {},
                             tex: { children: { 'wood.png': {}, 'leg.png': {}, 'seat.png': {} } } } };
  const out = await fromDrop(dropOf([entry('chair', tree)]));
  assert.deepEqual(names(out).sort(), ['chair.mtl', 'chair.obj', 'tex/leg.png', 'tex/seat.png', 'tex/wood.png']);
  assert.equal(out.find((e) => e.name === 'tex/seat.png').file.name, 'seat.png');
});

test('two dropped folders keep their folder names', async () => {
  const out = await fromDrop(dropOf([entry('a', { children: { 'a.obj': {} } }),
                                     entry('b', { children: { 'b.obj': {}, '__MACOSX': { children: { 'b.obj': {} } } } })]));
  assert.deepEqual(names(out).sort(), ['a/a.obj', 'b/b.obj']);
});

test('dropped files without folders, or a synthetic drop without entries: the files as they are', async () => {
  const files = [file('m.obj'), file('._m.obj'), file('m.mtl')];
  assert.deepEqual(names(await fromDrop({ files })), ['m.obj', 'm.mtl']);
  const plain = dropOf([entry('m.obj', {}), entry('m.mtl', {})], files);
  assert.deepEqual(names(await fromDrop(plain)), ['m.obj', 'm.mtl']);
  const noEntries = { items: [{ kind: 'file', webkitGetAsEntry: () => null }], files };
  assert.deepEqual(names(await fromDrop(noEntries)), ['m.obj', 'm.mtl']);
});
