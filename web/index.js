// The model list and a plain upload form, until the gallery and viewer (issue 4) replace them.
// Everything comes from the REST API; no OBJ is ever read here.
const tbody = document.querySelector('#models tbody');
const more = document.getElementById('more');
const status = document.getElementById('upload-status');
let next = '/api/models?limit=50';

function cell(row, content, cls) {
  const td = row.insertCell();
  if (cls) td.className = cls;
  if (content instanceof Node) td.append(content); else td.textContent = content;
}

function link(href, text) {
  const a = document.createElement('a');
  a.href = href;
  a.textContent = text;
  return a;
}

async function loadPage() {
  if (!next) return;
  const res = await fetch(next);
  const page = await res.json();
  for (const m of page.models) {
    const row = tbody.insertRow();
    cell(row, m.name);
    cell(row, (m.counts?.triangles ?? 0).toLocaleString(), 'num');
    cell(row, new Date(m.created).toLocaleString());
    const files = document.createElement('span');
    files.append(link(m.urls.gltf, 'glTF'), ' ', link(m.urls.glb, 'GLB'), ' ',
                 link(m.urls.self, 'JSON'));
    cell(row, files);
  }
  document.getElementById('empty').hidden = page.total > 0;
  next = page.next;
  more.hidden = !next;
}

more.addEventListener('click', (e) => { e.preventDefault(); loadPage(); });

document.getElementById('upload-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  const input = document.getElementById('files');
  if (!input.files.length) return;
  const form = new FormData();
  for (const f of input.files) form.append('file', f, f.name);
  status.className = '';
  status.textContent = 'Uploading and converting…';
  const res = await fetch('/api/models', { method: 'POST', body: form });
  const body = await res.json();
  if (!res.ok) {
    status.className = 'error';
    const where = body.file ? `${body.file}${body.line ? ':' + body.line : ''}` +
                              `${body.column ? ':' + body.column : ''}: ` : '';
    status.textContent = `${res.status}: ${where}${body.message}`;
    return;
  }
  const w = body.warnings?.length ? ` (${body.warnings.length} warnings)` : '';
  status.textContent = `Converted ${body.name}: ${body.stats.counts.triangles} triangles${w}.`;
  tbody.replaceChildren();
  next = '/api/models?limit=50';
  loadPage();
});

loadPage();
