#!/usr/bin/env node
// Validate glTF 2.0 assets (.gltf with external resources, or .glb) with the
// Khronos glTF validator (npm package `gltf-validator`, installed by `npm ci`).
//
// Usage:
//   node tests/tools/validate-gltf.mjs [--json] [--verbose] [--max-issues N] [--root DIR] FILE.gltf|FILE.glb [...]
//
//   Prints, per file:  "FILE: N errors, N warnings, N infos, N hints"
//   followed by every error as "  error CODE at POINTER: MESSAGE".
//   --verbose     also print warnings, infos and hints the same way.
//   --json        print the validator's full report JSON on stdout (one file: the
//                 report object; several files: an array of reports, in order);
//                 the summary lines then go to stderr.
//   --max-issues  cap on reported issues per file (default 0 = unlimited).
//   --root DIR    resources may resolve anywhere under DIR (not only the file's directory).
//
// External resources (buffers, images) are read only from the .gltf's own directory
// tree: a URI that resolves (after symlinks) outside it is refused, and the refusal
// is reported by the validator as an error. data: URIs are handled by the validator.
//
// Exit status: 0 if every file was read and has no errors, 1 otherwise, 2 on bad usage.

import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
let validator;
try {
  validator = require('gltf-validator');
} catch (e) {
  process.stderr.write(`validate-gltf: cannot load gltf-validator (${e.message}); run \`npm ci\` in the repository root\n`);
  process.exit(2);
}

function usage(msg) {
  if (msg) process.stderr.write(`validate-gltf: ${msg}\n`);
  process.stderr.write('usage: node tests/tools/validate-gltf.mjs [--json] [--verbose] [--max-issues N] FILE.gltf|FILE.glb [...]\n');
  process.exit(2);
}

const files = [];
let json = false;
let verbose = false;
let maxIssues = 0;
let root = null;
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; i++) {
  const a = argv[i];
  if (a === '--json') json = true;
  else if (a === '--verbose' || a === '-v') verbose = true;
  else if (a === '--max-issues') {
    const n = Number(argv[++i]);
    if (!Number.isInteger(n) || n < 0) usage('--max-issues needs a non-negative integer');
    maxIssues = n;
  } else if (a === '--root') {
    root = argv[++i];
    if (!root) usage('--root needs a directory');
  } else if (a === '-h' || a === '--help') usage();
  else if (a === '--') { files.push(...argv.slice(i + 1)); break; }
  else if (a.startsWith('-') && a !== '-') usage(`unknown option ${a}`);
  else files.push(a);
}
if (files.length === 0) usage('no input files');

// Summary/diagnostic output: stdout normally, stderr when stdout carries JSON.
const out = (s) => (json ? process.stderr : process.stdout).write(s + '\n');

const SEVERITY = ['error', 'warning', 'info', 'hint'];

function isInside(dir, target) {
  const rel = path.relative(dir, target);
  return rel === '' ? false : !rel.startsWith('..') && !path.isAbsolute(rel);
}

function makeResourceLoader(file) {
  const base = path.dirname(path.resolve(file));
  // Resources may resolve anywhere under --root (a mirror of a server's URL tree, for
  // documents that point at ../../models/ID/...), else under the file's own directory.
  const dir = root ? path.resolve(root) : base;
  let realDir;
  try { realDir = fs.realpathSync(dir); } catch { realDir = dir; }
  return async (uri) => {
    let rel;
    try {
      rel = decodeURIComponent(uri);
    } catch {
      throw new Error(`invalid URI encoding: ${uri}`);
    }
    // Only plain relative paths: no scheme (http:, file:, ...), no absolute paths.
    if (/^[a-zA-Z][a-zA-Z0-9+.-]*:/.test(rel) || path.isAbsolute(rel) || rel.includes('\0')) {
      throw new Error(`refusing non-relative URI: ${uri}`);
    }
    const target = path.resolve(base, rel);
    if (!isInside(dir, target)) throw new Error(`refusing URI outside ${dir}: ${uri}`);
    let real;
    try {
      real = await fs.promises.realpath(target);
    } catch (e) {
      throw new Error(`cannot read ${uri}: ${e.code || e.message}`);
    }
    if (!isInside(realDir, real)) throw new Error(`refusing URI that resolves outside ${realDir}: ${uri}`);
    const data = await fs.promises.readFile(real);
    return new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  };
}

async function validateFile(file) {
  let bytes;
  try {
    const buf = await fs.promises.readFile(file);
    bytes = new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
  } catch (e) {
    out(`${file}: cannot read: ${e.code || e.message}`);
    return { ok: false, report: null };
  }
  const ext = path.extname(file).toLowerCase();
  const options = {
    uri: path.basename(file),
    maxIssues,
    writeTimestamp: false,
    externalResourceFunction: makeResourceLoader(file),
  };
  if (ext === '.glb') options.format = 'glb';
  else if (ext === '.gltf') options.format = 'gltf';
  let report;
  try {
    report = await validator.validateBytes(bytes, options);
  } catch (e) {
    // Rejection: invalid arguments or undetectable format.
    out(`${file}: validator failed: ${e && e.message ? e.message : String(e)}`);
    return { ok: false, report: null };
  }
  const is = report.issues;
  out(`${file}: ${is.numErrors} errors, ${is.numWarnings} warnings, ${is.numInfos} infos, ${is.numHints} hints${is.truncated ? ' (truncated)' : ''}`);
  for (const m of is.messages) {
    if (m.severity !== 0 && !verbose) continue;
    const where = m.pointer ? m.pointer : (m.offset !== undefined ? `byte ${m.offset}` : '(document)');
    out(`  ${SEVERITY[m.severity] || m.severity} ${m.code} at ${where}: ${m.message}`);
  }
  return { ok: is.numErrors === 0, report };
}

let failed = false;
const reports = [];
for (const f of files) {
  const { ok, report } = await validateFile(f);
  if (!ok) failed = true;
  reports.push(report);
}
if (json) {
  process.stdout.write(JSON.stringify(files.length === 1 ? reports[0] : reports, null, 2) + '\n');
}
process.exitCode = failed ? 1 : 0;
