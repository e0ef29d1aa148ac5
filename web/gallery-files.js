// Which files an upload sends, and under which names: files picked one by one keep their
// names; a folder (picked or dropped) sends its files relative to it, the way its MTL refers
// to textures in subfolders ("tex/wood.png"). Files the OS leaves beside models are skipped.

const JUNK = /^(\.|__MACOSX$|Thumbs\.db$|desktop\.ini$)/i;

function wanted(path) {
  return !path.split('/').some((part) => JUNK.test(part));
}

// "chair/tex/wood.png" -> "tex/wood.png": the folder itself is the model, not part of a name.
function withoutTop(path) {
  const slash = path.indexOf('/');
  return slash < 0 ? path : path.slice(slash + 1);
}

export function fromFileList(list) {
  return [...list].filter((f) => wanted(f.name)).map((file) => ({ file, name: file.name }));
}

// An <input webkitdirectory> gives every file with webkitRelativePath "folder/...".
export function fromFolderInput(list) {
  return [...list]
    .map((file) => ({ file, name: withoutTop(file.webkitRelativePath || file.name) }))
    .filter((e) => wanted(e.name));
}

function readBatch(reader) {
  return new Promise((resolve, reject) => reader.readEntries(resolve, reject));
}

function fileOf(entry) {
  return new Promise((resolve, reject) => entry.file(resolve, reject));
}

// Every file under a dropped entry; readEntries answers in batches until one is empty.
async function walk(entry, prefix, out) {
  if (entry.isFile) {
    out.push({ file: await fileOf(entry), name: prefix + entry.name });
    return;
  }
  const reader = entry.createReader();
  for (let batch = await readBatch(reader); batch.length; batch = await readBatch(reader)) {
    for (const child of batch) await walk(child, `${prefix}${entry.name}/`, out);
  }
}

// Must run inside the drop event: the DataTransfer's items are gone once it returns, so the
// entries are taken now and read afterwards. Synthetic drops (and some browsers) have no
// entries; their files are used as they are.
export function fromDrop(dataTransfer) {
  const items = [...(dataTransfer.items ?? [])].filter((i) => i.kind === 'file');
  const entries = items.map((i) => i.webkitGetAsEntry?.() ?? null);
  const files = fromFileList(dataTransfer.files ?? []);
  if (!entries.length || entries.some((e) => !e) || !entries.some((e) => e.isDirectory)) {
    return Promise.resolve(files);
  }
  return (async () => {
    const out = [];
    for (const entry of entries) await walk(entry, '', out);
    // One folder dropped: names are relative to it, as for a picked folder.
    const names = entries.length === 1 ? out.map((e) => ({ ...e, name: withoutTop(e.name) })) : out;
    return names.filter((e) => wanted(e.name));
  })();
}
