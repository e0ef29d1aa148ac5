// Uploads: POST /api/models as multipart/form-data (a "file" field per file, with its name),
// by XMLHttpRequest because fetch() reports no upload progress. The upload area's data-state
// says where it is (idle, uploading, converting, done, error) and the <progress> element's
// value/max follow the bytes sent, so people and tests can both see it.
import { fromDrop, fromFileList, fromFolderInput } from './gallery-files.js';

const TOKEN_KEY = 'vitrine.token';

// localStorage throws where storage is disabled; the token then lasts as long as the page.
let tokenInMemory = '';
export function storedToken() {
  try { return localStorage.getItem(TOKEN_KEY) ?? ''; } catch { return tokenInMemory; }
}
function storeToken(value) {
  tokenInMemory = value;
  try {
    if (value) localStorage.setItem(TOKEN_KEY, value); else localStorage.removeItem(TOKEN_KEY);
  } catch { /* kept in memory only */ }
}

export function formatBytes(n) {
  if (n < 1024) return `${n} B`;
  const units = ['KiB', 'MiB', 'GiB'];
  let i = -1;
  do { n /= 1024; i++; } while (n >= 1024 && i < units.length - 1);
  return `${n.toFixed(n < 10 ? 1 : 0)} ${units[i]}`;
}

function parseJson(text) {
  try { return JSON.parse(text); } catch { return null; }
}

// Resolves with {status, statusText, body, retryAfter} for every answer, and status 0 when
// none came (the connection failed or was closed); never rejects.
export function send(entries, { token, onProgress, onSent }) {
  const form = new FormData();
  for (const { file, name } of entries) form.append('file', file, name);
  return new Promise((resolve) => {
    const xhr = new XMLHttpRequest();
    xhr.open('POST', '/api/models');
    xhr.setRequestHeader('Accept', 'application/json');
    if (token) xhr.setRequestHeader('Authorization', `Bearer ${token}`);
    xhr.upload.addEventListener('progress', (e) => {
      if (e.lengthComputable) onProgress(e.loaded, e.total);
    });
    xhr.upload.addEventListener('load', () => onSent());
    xhr.addEventListener('load', () => resolve({
      status: xhr.status,
      statusText: xhr.statusText,
      body: parseJson(xhr.responseText),
      retryAfter: xhr.getResponseHeader('Retry-After'),
    }));
    const failed = () => resolve({ status: 0, statusText: '', body: null, retryAfter: null });
    xhr.addEventListener('error', failed);
    xhr.addEventListener('abort', failed);
    xhr.addEventListener('timeout', failed);
    xhr.send(form);
  });
}

// "bad.obj:2:7: " with the parts the error has; "" when it has no place.
export function where(err) {
  if (!err?.file) return '';
  let s = err.file;
  if (err.line) {
    s += `:${err.line}`;
    if (err.column) s += `:${err.column}`;
  }
  return `${s}: `;
}

// The failure in two parts: `lead` (what and the HTTP status) and `detail` (the server's
// message with its place, as the converter prints it).
export function describeFailure({ status, statusText, body, retryAfter }) {
  if (status === 0) {
    return {
      lead: 'The upload did not reach the server',
      detail: 'the connection failed or was closed (is the server running? an upload over its size limit may also be cut off).',
    };
  }
  const code = body?.error ? `, ${body.error}` : '';
  const lead = `Upload failed (HTTP ${status}${statusText ? ` ${statusText}` : ''}${code})`;
  if (status === 401) {
    return {
      lead,
      detail: 'this server needs an access token for uploads. Enter it under “Access token” and upload again.',
      needsToken: true,
    };
  }
  let detail = body?.message ? `${where(body)}${body.message}` : 'the server gave no reason.';
  if (retryAfter) detail += ` Try again in ${retryAfter} s.`;
  return { lead, detail };
}

function warningText(w) {
  return `${where(w)}${w.message}`;
}

// The upload area: file pickers, drops anywhere on the page, progress, the result.
export class UploadPanel {
  constructor(doc, { onModel }) {
    const $ = (id) => doc.getElementById(id);
    this.doc = doc;
    this.onModel = onModel;
    this.area = $('upload-area');
    this.files = $('upload-files');
    this.folder = $('upload-folder');
    this.progress = $('upload-progress');
    this.bytes = $('upload-bytes');
    this.status = $('upload-status');
    this.warningsBox = $('upload-warnings-box');
    this.warnings = $('upload-warnings');
    this.tokenBox = $('token-box');
    this.token = $('token');
    this.files.addEventListener('change', () => this.pick(fromFileList(this.files.files)));
    this.folder.addEventListener('change', () => this.pick(fromFolderInput(this.folder.files)));
    this.listenForDrops();
    this.setUpToken($('token-form'), $('token-clear'), $('token-status'));
  }

  busy() {
    return this.area.dataset.state === 'uploading' || this.area.dataset.state === 'converting';
  }

  pick(entries) {
    this.files.value = '';
    this.folder.value = '';
    this.upload(entries);
  }

  // dragenter/dragleave fire for every element crossed, so a depth count tells when the drag
  // has really left the page. Drags that carry no files (text, links) are left alone.
  listenForDrops() {
    let depth = 0;
    const carriesFiles = (e) => [...(e.dataTransfer?.types ?? [])].includes('Files');
    const highlight = (on) => this.doc.body.classList.toggle('dragging', on);
    this.doc.addEventListener('dragenter', (e) => {
      if (!carriesFiles(e)) return;
      e.preventDefault();
      depth++;
      highlight(!this.busy());
    });
    this.doc.addEventListener('dragover', (e) => {
      if (!carriesFiles(e)) return;
      e.preventDefault();
      e.dataTransfer.dropEffect = this.busy() ? 'none' : 'copy';
    });
    this.doc.addEventListener('dragleave', (e) => {
      if (!carriesFiles(e)) return;
      depth = Math.max(0, depth - 1);
      if (depth === 0) highlight(false);
    });
    this.doc.addEventListener('drop', (e) => {
      if (!carriesFiles(e)) return;
      e.preventDefault();
      depth = 0;
      highlight(false);
      if (!this.busy()) fromDrop(e.dataTransfer).then((entries) => this.upload(entries));
    });
  }

  setUpToken(form, clear, status) {
    this.token.value = storedToken();
    form.addEventListener('submit', (e) => {
      e.preventDefault();
      storeToken(this.token.value.trim());
      status.textContent = this.token.value.trim()
        ? 'Saved: uploads from this browser send it.' : 'No token saved.';
    });
    clear.addEventListener('click', () => {
      this.token.value = '';
      storeToken('');
      status.textContent = 'Forgotten.';
    });
  }

  setState(state) {
    this.area.dataset.state = state;
    this.files.disabled = this.folder.disabled = this.busy();
  }

  say(lead, detail = '') {
    const strong = this.doc.createElement('strong');
    strong.textContent = lead;
    this.status.replaceChildren(strong);
    if (detail) {
      const span = this.doc.createElement('span');
      span.className = 'status-detail';
      span.textContent = detail;
      this.status.append(': ', span);
    }
  }

  showProgress(loaded, total) {
    this.progress.max = total;
    this.progress.value = loaded;
    this.bytes.textContent = `${formatBytes(loaded)} of ${formatBytes(total)}`;
  }

  showWarnings(model) {
    const list = model.warnings ?? [];
    this.warnings.replaceChildren(...list.map((w) => {
      const li = this.doc.createElement('li');
      const code = this.doc.createElement('code');
      code.textContent = w.code;
      li.append(warningText(w), ' ', code);
      return li;
    }));
    const more = (model.warnings_total ?? list.length) - list.length;
    if (more > 0) {
      const li = this.doc.createElement('li');
      li.textContent = `and ${more} more (all of them: ${model.urls?.self ?? 'the model’s JSON'})`;
      this.warnings.append(li);
    }
    this.warningsBox.hidden = list.length === 0;
  }

  describeStart(entries) {
    const first = entries[0].name;
    return entries.length === 1 ? `Uploading ${first}` : `Uploading ${first} and ${entries.length - 1} more`;
  }

  async upload(entries) {
    if (this.busy() || !entries.length) return;
    const total = entries.reduce((sum, e) => sum + e.file.size, 0);
    this.warningsBox.hidden = true;
    this.setState('uploading');
    this.showProgress(0, total || 1);
    this.say(this.describeStart(entries));
    const result = await send(entries, {
      // What the field holds, saved or not: typing a token and uploading should just work.
      token: this.token.value.trim() || storedToken(),
      onProgress: (loaded, sent) => this.showProgress(loaded, sent),
      onSent: () => {
        this.progress.value = this.progress.max;
        this.setState('converting');
        this.say('Converting…');
      },
    });
    if (result.status === 201 && result.body?.id) this.succeeded(result.body);
    else this.failed(result);
  }

  succeeded(model) {
    const counts = model.stats?.counts ?? model.counts ?? {};
    const n = model.warnings_total ?? model.warnings?.length ?? 0;
    this.setState('done');
    this.say(`Converted ${model.name}`,
      `${(counts.triangles ?? 0).toLocaleString()} triangles${n ? `, ${n} warning${n === 1 ? '' : 's'}` : ''}.`);
    this.showWarnings(model);
    this.onModel(model);
  }

  failed(result) {
    const { lead, detail, needsToken } = describeFailure(result);
    this.setState('error');
    this.say(lead, detail);
    if (needsToken) {
      this.tokenBox.open = true;
      this.token.focus();
    }
  }
}
