// Shared by the browser suites: the real vitrined on port 0 with a temp data directory, a
// headless Chromium (Debian's, driven by playwright-core), pages whose console errors, failed
// requests and CSP violations are collected, fixture files, and ok/FAIL counting.
//
// A suite exits 77 (meson's "skipped") with the reason when Chromium or playwright-core is
// missing, 1 when a check failed, 0 otherwise.
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

export const SOURCE_ROOT = process.env.VITRINE_SOURCE_ROOT
  || path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
export const SAMPLE_DIR = path.join(SOURCE_ROOT, 'tests', 'fixtures', 'sample');
const VITRINED = process.env.VITRINED || path.join(SOURCE_ROOT, 'build', 'server', 'vitrined');
export const VITRINED_NOTHUMBS = process.env.VITRINED_NOTHUMBS ||
  path.join(SOURCE_ROOT, 'build', 'server', 'vitrined-nothumbs');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

// PLATFORM.md, "WebGL in headless Chromium": these flags, and nothing but loopback.
const CHROMIUM_ARGS = [
  '--no-sandbox', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync', '--disable-quic',
  '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1',
];

export const SKIP = 77;

// ---- Counting ------------------------------------------------------------------------------

export class Checks {
  constructor() {
    this.passed = 0;
    this.failed = 0;
  }

  check(name, cond, detail = '') {
    if (cond) {
      this.passed++;
      console.log(`ok   ${name}`);
    } else {
      this.failed++;
      console.log(`FAIL ${name}: ${String(detail).slice(0, 1500)}`);
    }
    return cond;
  }

  done() {
    console.log(`${this.passed} passed, ${this.failed} failed`);
    return this.failed ? 1 : 0;
  }
}

// ---- What is needed ------------------------------------------------------------------------

// playwright-core from the checkout's node_modules, or null (and why) when it cannot be had.
export async function loadPlaywright() {
  if (!existsSync(CHROMIUM)) return { why: `${CHROMIUM} is missing (apt-get install chromium)` };
  const require = createRequire(path.join(SOURCE_ROOT, 'package.json'));
  let entry;
  try {
    entry = require.resolve('playwright-core');
  } catch {
    return { why: 'node_modules/playwright-core is missing (npm ci)' };
  }
  const mod = await import(pathToFileURL(entry).href);
  return { chromium: (mod.default ?? mod).chromium };
}

export function launchBrowser(chromium) {
  return chromium.launch({ executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS });
}

// ---- The daemon ----------------------------------------------------------------------------

export class Daemon {
  // binary: another vitrined to run (VITRINED_NOTHUMBS: the build without thumbnails).
  constructor(args = [], { binary = VITRINED } = {}) {
    this.args = args;
    this.binary = binary;
    this.dir = mkdtempSync(path.join(os.tmpdir(), 'vitrine-browser-'));
    this.log = '';
    this.port = 0;
  }

  // Resolves once vitrined prints "serving DIR on http://127.0.0.1:PORT/". It serves the
  // checkout's web/, whatever was installed, so the pages under test are these.
  start(timeoutMs = 60000) {
    const args = ['--listen', '127.0.0.1:0', '--data', path.join(this.dir, 'data'),
      '--web', path.join(SOURCE_ROOT, 'web'), ...this.args];
    this.proc = spawn(this.binary, args, { stdio: ['ignore', 'pipe', 'pipe'] });
    this.proc.stderr.on('data', (d) => { this.log += d; });
    this.exited = new Promise((resolve) => this.proc.on('exit', (code, sig) => resolve(code ?? sig)));
    return new Promise((resolve, reject) => {
      let out = '';
      const timer = setTimeout(() => reject(new Error(`vitrined did not start: ${this.log}`)),
        timeoutMs);
      this.proc.stdout.on('data', (d) => {
        out += d;
        const m = /http:\/\/127\.0\.0\.1:(\d+)\//.exec(out);
        if (m && !this.port) {
          clearTimeout(timer);
          this.port = Number(m[1]);
          resolve(this);
        }
      });
      this.exited.then((code) => {
        clearTimeout(timer);
        reject(new Error(`vitrined exited (${code}) before serving: ${this.log}`));
      });
    });
  }

  url(p = '/') {
    return `http://127.0.0.1:${this.port}${p}`;
  }

  // SIGTERM, and SIGKILL if it lingers; the temp store goes with it. Returns the exit status.
  async stop() {
    let status = null;
    if (this.proc && this.proc.exitCode === null && this.proc.signalCode === null) {
      this.proc.kill('SIGTERM');
      const timer = setTimeout(() => this.proc.kill('SIGKILL'), 30000);
      status = await this.exited;
      clearTimeout(timer);
    }
    rmSync(this.dir, { recursive: true, force: true });
    return status;
  }

  // An upload straight over HTTP (no browser), for tests that need models already there.
  async uploadObj(name, objText) {
    const res = await fetch(this.url(`/api/models?filename=${encodeURIComponent(name)}.obj`
      + `&name=${encodeURIComponent(name)}`), {
      method: 'POST', headers: { 'Content-Type': 'model/obj' }, body: objText,
    });
    if (res.status !== 201) throw new Error(`upload ${name}: ${res.status} ${await res.text()}`);
    return res.json();
  }

  async getJson(p) {
    const res = await fetch(this.url(p));
    return { status: res.status, body: await res.json() };
  }
}

// ---- Pages and what went wrong on them -----------------------------------------------------

// Every console error, uncaught exception, failed request, error response and CSP violation
// of a page. A test names the ones it expects (the thumbnails' 501s, an upload's 400) with
// allow(); the rest are its problems.
export class Watched {
  constructor(page) {
    this.page = page;
    this.events = [];
    this.allowed = [];
    page.on('console', (msg) => {
      if (msg.type() === 'error') {
        this.events.push({ kind: 'console', text: msg.text(), url: msg.location()?.url ?? '' });
      }
    });
    page.on('pageerror', (err) => this.events.push({ kind: 'exception', text: String(err), url: '' }));
    page.on('requestfailed', (req) => this.events.push({
      kind: 'requestfailed', text: req.failure()?.errorText ?? '', url: req.url(),
    }));
    page.on('response', (res) => {
      if (res.status() >= 400) {
        this.events.push({ kind: 'response', text: String(res.status()), url: res.url() });
      }
    });
  }

  // Reports securitypolicyviolation events through a binding: they also reach the console,
  // but the event says exactly which directive, and it cannot be missed by a message filter.
  async install() {
    await this.page.exposeBinding('__vitrineCsp', (_src, v) => this.events.push({
      kind: 'csp', text: `${v.directive} blocked ${v.blocked}`, url: v.source,
    }));
    await this.page.addInitScript(() => {
      document.addEventListener('securitypolicyviolation', (e) => {
        window.__vitrineCsp({ directive: e.violatedDirective, blocked: e.blockedURI,
          source: `${e.sourceFile}:${e.lineNumber}` });
      });
    });
    return this;
  }

  // kind ('console', 'response', ...) and a RegExp tested on "text url".
  allow(kind, re) {
    this.allowed.push({ kind, re });
  }

  problems() {
    return this.events.filter((e) => !this.allowed.some(
      (a) => (a.kind === '*' || a.kind === e.kind) && a.re.test(`${e.text} ${e.url}`)));
  }

  describe(events = this.problems()) {
    return events.map((e) => `[${e.kind}] ${e.text} ${e.url}`).join('\n');
  }
}

// One check: the page logged no console error, no request failed or got 4xx/5xx, and no CSP
// directive was violated (beyond what watched allows).
export function noProblems(checks, name, watched) {
  const problems = watched.problems();
  checks.check(`${name}: no console errors, failed requests or CSP violations`,
    problems.length === 0, watched.describe(problems));
}

// Thumbnails answer 501 until the server renders them; the gallery shows a placeholder then.
export function allowThumbnail501(watched) {
  watched.allow('response', /^501 .*\/thumbnail\.png$/);
  watched.allow('console', /status of 501 .*\/thumbnail\.png$/);
  // A reload or a closed page cancels thumbnails still loading; nothing is wrong then.
  watched.allow('requestfailed', /^net::ERR_ABORTED .*\/thumbnail\.png$/);
}

export async function openPage(browser, url, { viewport } = {}) {
  const context = await browser.newContext({ viewport: viewport ?? { width: 1200, height: 900 } });
  const page = await context.newPage();
  const watched = await new Watched(page).install();
  allowThumbnail501(watched);
  if (url) await page.goto(url);
  return { context, page, watched };
}

// ---- Fixtures ------------------------------------------------------------------------------

// A file for setInputFiles or a synthetic drop: {name, mimeType, buffer}.
export function sampleFile(name, as = name) {
  const types = { obj: 'model/obj', mtl: 'model/mtl', png: 'image/png' };
  return {
    name: as,
    mimeType: types[path.extname(name).slice(1)] ?? 'application/octet-stream',
    buffer: readFileSync(path.join(SAMPLE_DIR, name)),
  };
}

export function textFile(name, text) {
  return { name, mimeType: 'model/obj', buffer: Buffer.from(text) };
}

// A grid of n x n quads (2 n^2 triangles), some 56 n^2 bytes: n = 220 is about 2.7 MB, big
// enough that an upload sends many progress events, small enough to convert in a second.
export function gridObj(n) {
  const lines = ['# generated by tests/browser/harness.mjs', 'o grid'];
  for (let y = 0; y <= n; y++) {
    for (let x = 0; x <= n; x++) {
      const h = Math.sin(x * 0.3) * Math.cos(y * 0.3) * 0.05;
      lines.push(`v ${(x / n).toFixed(6)} ${h.toFixed(6)} ${(y / n).toFixed(6)}`);
    }
  }
  const at = (x, y) => y * (n + 1) + x + 1;
  for (let y = 0; y < n; y++) {
    for (let x = 0; x < n; x++) {
      lines.push(`f ${at(x, y)} ${at(x + 1, y)} ${at(x + 1, y + 1)} ${at(x, y + 1)}`);
    }
  }
  return `${lines.join('\n')}\n`;
}

// ---- Running -------------------------------------------------------------------------------

function withTimeout(promise, ms, what) {
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Error(`${what} took over ${ms / 1000} s`)), ms);
  });
  return Promise.race([promise, timeout]).finally(() => clearTimeout(timer));
}

// Runs each test (an async function of the browser and the Checks) in turn; an exception
// fails that test and the next one runs. Exits with the suite's status.
export async function runSuite(tests, { setUp, tearDown, testTimeoutMs = 120000 } = {}) {
  const pw = await loadPlaywright();
  if (!pw.chromium) {
    console.log(`skip: ${pw.why}`);
    process.exit(SKIP);
  }
  // Not a skip: meson builds it first, so its absence is a broken setup.
  if (!existsSync(VITRINED)) {
    console.log(`FAIL ${VITRINED} is not built (set VITRINED)`);
    process.exit(1);
  }
  const checks = new Checks();
  const started = Date.now();
  // BROWSER_TESTS=paging,token runs the tests whose names contain one of those words.
  const only = process.env.BROWSER_TESTS?.split(',').filter(Boolean);
  const ctx = { browser: await launchBrowser(pw.chromium), checks };
  let status = 1;
  try {
    if (setUp) await setUp(ctx);
    for (const [name, fn] of Object.entries(tests)) {
      if (only && !only.some((word) => name.includes(word))) continue;
      const t0 = Date.now();
      try {
        await withTimeout(fn(ctx), testTimeoutMs, name);
      } catch (e) {
        checks.check(name, false, e.stack ?? e);
      }
      console.log(`#    ${name}: ${((Date.now() - t0) / 1000).toFixed(1)} s`);
    }
  } finally {
    if (tearDown) await tearDown(ctx).catch((e) => checks.check('tear down', false, e));
    await ctx.browser.close();
    console.log(`#    total: ${((Date.now() - started) / 1000).toFixed(1)} s`);
    status = checks.done();
  }
  process.exit(status);
}
