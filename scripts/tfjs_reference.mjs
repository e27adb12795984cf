#!/usr/bin/env node
// Numerical reference for the TFJS-graph -> ONNX conversion: runs a TensorFlow.js graph model
// (model.json + weight shards) on the pure-JS CPU backend of @tensorflow/tfjs 4.x and writes
// every requested output as raw float32 little-endian + a shape json.  For NanoDet it also writes
// a reference decode of the heads (see decodeNanodet below); CenterNet decodes itself in its
// graph (output tower_0/detections).
//
//   node scripts/tfjs_reference.mjs --model M.json --input X.f32 [--shape 1,512,512,3]
//        --out DIR [--outputs a,b] [--tfjs DIR] [--decode auto|nanodet|none]
//
// --input: raw float32 LE; its shape comes from --shape or from the json header next to it
//   (X.json, {"shape": [...]}).  --tfjs: a folder whose node_modules holds @tensorflow/tfjs
//   (default: $TFJS_DIR, else build/tfjs, else /tmp/tfjs).  --outputs: default every output of
//   the model's signature.  Files written to DIR:
//   <safe name>.f32 + <safe name>.json ({name, shape, dtype, file}) per output, where the safe
//   name replaces every character outside [A-Za-z0-9_.-] with "_"; outputs.json (name -> those
//   json bodies, plus "_meta": model, tfjs version, backend, seconds); nanodet_detections.json
//   when decoded.
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';
import process from 'node:process';

function parseArgs(argv) {
  const args = { decode: 'auto' };
  for (let i = 0; i < argv.length; i += 1) {
    const key = argv[i];
    if (!key.startsWith('--')) throw new Error(`unexpected argument ${key}`);
    const value = argv[i + 1];
    if (value === undefined) throw new Error(`${key} needs a value`);
    args[key.slice(2)] = value;
    i += 1;
  }
  for (const need of ['model', 'input', 'out']) {
    if (!args[need]) throw new Error(`--${need} is required`);
  }
  return args;
}

function loadTf(tfjsDir) {
  const here = path.dirname(new URL(import.meta.url).pathname);
  const candidates = [tfjsDir, process.env.TFJS_DIR, path.join(here, '..', 'build', 'tfjs'), '/tmp/tfjs']
    .filter(Boolean);
  for (const dir of candidates) {
    const pkg = path.join(dir, 'node_modules', '@tensorflow', 'tfjs', 'package.json');
    if (fs.existsSync(pkg)) {
      const require = createRequire(path.join(path.resolve(dir), 'package.json'));
      const tf = require('@tensorflow/tfjs');
      return { tf, version: JSON.parse(fs.readFileSync(pkg, 'utf8')).version, dir };
    }
  }
  throw new Error(`@tensorflow/tfjs not found under ${candidates.join(', ')} (make tfjs-reference)`);
}

function readInput(file, shapeArg) {
  let shape;
  if (shapeArg) {
    shape = shapeArg.split(',').map(Number);
  } else {
    const header = file.replace(/\.[^./]+$/, '') + '.json';
    shape = JSON.parse(fs.readFileSync(header, 'utf8')).shape;
  }
  const bytes = fs.readFileSync(file);
  const count = shape.reduce((a, b) => a * b, 1);
  if (bytes.length !== count * 4) {
    throw new Error(`${file}: ${bytes.length} bytes, shape ${shape} needs ${count * 4}`);
  }
  // copy into an aligned buffer; the host is little-endian (x86/arm)
  const data = new Float32Array(count);
  new Uint8Array(data.buffer).set(bytes);
  return { data, shape };
}

function safeName(name) {
  return name.replace(/[^A-Za-z0-9_.-]/g, '_');
}

async function loadModel(tf, modelPath) {
  const json = JSON.parse(fs.readFileSync(modelPath, 'utf8'));
  const dir = path.dirname(modelPath);
  const weightSpecs = [];
  const shards = [];
  for (const group of json.weightsManifest) {
    weightSpecs.push(...group.weights);
    for (const p of group.paths) shards.push(fs.readFileSync(path.join(dir, p)));
  }
  const total = shards.reduce((a, b) => a + b.length, 0);
  const weightData = new ArrayBuffer(total);
  const view = new Uint8Array(weightData);
  let offset = 0;
  for (const shard of shards) {
    view.set(shard, offset);
    offset += shard.length;
  }
  const handler = tf.io.fromMemory({ modelTopology: json.modelTopology, weightSpecs, weightData });
  const model = await tf.loadGraphModel(handler);
  return { model, json };
}

// ---------------------------------------------------------------- NanoDet reference decode
// Written from the head description (GFL, NanoDet):
//   levels of stride 8/16/32 over the 416 input (52^2, 26^2, 13^2 cells, row-major, y then x);
//   cell centre = ((col + 0.5) * stride, (row + 0.5) * stride);
//   per side (left, top, right, bottom) distance = sum_k softmax(bins)_k * k * stride, 11 bins
//   (reg_max 10), the 44 values side-major; box = (cx - l, cy - t, cx + r, cy + b) in input px.
// Two candidate rules, both written:
//   best_class: each cell's best class (lowest index on ties) with score >= thr; no clamping.
//   upstream:   like NanoDet's get_bboxes/multiclass_nms: every (cell, class) with score > thr,
//               boxes clamped to [0, 416]; several classes of one cell may survive.
// Then, for both: stable sort by score (descending, candidate order on ties), greedy NMS within
// each class (a box is dropped when its IoU with a kept box of its class is > iou), first
// max_det kept.  IoU on continuous coordinates (no +1).
const NANODET = { inputSize: 416, strides: [8, 16, 32], bins: 11, scoreThr: 0.05, iou: 0.6, maxDet: 100 };

function iou(a, b) {
  const w = Math.min(a[2], b[2]) - Math.max(a[0], b[0]);
  const h = Math.min(a[3], b[3]) - Math.max(a[1], b[1]);
  if (w <= 0 || h <= 0) return 0;
  const inter = w * h;
  const union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
  return union > 0 ? inter / union : 0;
}

function classNms(cands, iouThr, maxDet) {
  const order = cands.map((c, i) => i).sort((i, j) => (cands[j][4] - cands[i][4]) || (i - j));
  const kept = [];
  for (const i of order) {
    const c = cands[i];
    if (kept.some((k) => k[5] === c[5] && iou(k, c) > iouThr)) continue;
    kept.push(c);
    if (kept.length >= maxDet) break;
  }
  return kept;
}

function decodeNanodet(outputs, cfg = NANODET) {
  // group the six heads by cell count; the 80-wide one holds scores, the 44-wide distributions
  const levels = cfg.strides.map((stride) => {
    const side = Math.ceil(cfg.inputSize / stride);
    const cells = side * side;
    const heads = Object.values(outputs).filter((o) => o.shape[1] === cells);
    const scores = heads.find((o) => o.shape[2] !== 4 * cfg.bins);
    const dist = heads.find((o) => o.shape[2] === 4 * cfg.bins);
    if (!scores || !dist) throw new Error(`no heads with ${cells} cells`);
    return { stride, side, cells, scores, dist };
  });
  const best = [];
  const upstream = [];
  const bins = cfg.bins;
  for (const { stride, side, cells, scores, dist } of levels) {
    const nc = scores.shape[2];
    for (let cell = 0; cell < cells; cell += 1) {
      const row = Math.floor(cell / side);
      const col = cell % side;
      const cx = (col + 0.5) * stride;
      const cy = (row + 0.5) * stride;
      let bestScore = -Infinity;
      let bestClass = -1;
      let anyUp = false;
      for (let c = 0; c < nc; c += 1) {
        const s = scores.data[cell * nc + c];
        if (s > bestScore) { bestScore = s; bestClass = c; }
        if (s > cfg.scoreThr) anyUp = true;
      }
      if (bestScore < cfg.scoreThr && !anyUp) continue;
      const d = [0, 0, 0, 0];
      for (let k = 0; k < 4; k += 1) {
        const base = cell * 4 * bins + k * bins;
        let m = -Infinity;
        for (let b = 0; b < bins; b += 1) m = Math.max(m, dist.data[base + b]);
        let z = 0;
        let acc = 0;
        for (let b = 0; b < bins; b += 1) {
          const e = Math.exp(dist.data[base + b] - m);
          z += e;
          acc += e * b;
        }
        d[k] = (acc / z) * stride;
      }
      const box = [cx - d[0], cy - d[1], cx + d[2], cy + d[3]];
      if (bestScore >= cfg.scoreThr) best.push([...box, bestScore, bestClass]);
      if (anyUp) {
        const clamp = (v) => Math.min(Math.max(v, 0), cfg.inputSize);
        const cbox = box.map(clamp);
        for (let c = 0; c < nc; c += 1) {
          const s = scores.data[cell * nc + c];
          if (s > cfg.scoreThr) upstream.push([...cbox, s, c]);
        }
      }
    }
  }
  return {
    config: cfg,
    columns: ['x1', 'y1', 'x2', 'y2', 'score', 'class'],
    best_class: classNms(best, cfg.iou, cfg.maxDet),
    upstream: classNms(upstream, cfg.iou, cfg.maxDet),
    candidates: { best_class: best.length, upstream: upstream.length },
  };
}

// ---------------------------------------------------------------- main
async function main() {
  const args = parseArgs(process.argv.slice(2));
  const { tf, version } = loadTf(args.tfjs);
  await tf.setBackend('cpu');
  await tf.ready();
  const { model, json } = await loadModel(tf, args.model);
  const sig = json.signature || {};
  const inputName = Object.keys(sig.inputs || {})[0] || model.inputs[0].name;
  const names = args.outputs ? args.outputs.split(',') : Object.keys(sig.outputs || {}).sort();
  const { data, shape } = readInput(args.input, args.shape);
  const x = tf.tensor(data, shape, 'float32');
  const t0 = Date.now();
  let results = await model.executeAsync({ [inputName]: x }, names);
  if (!Array.isArray(results)) results = [results];
  const seconds = (Date.now() - t0) / 1000;
  fs.mkdirSync(args.out, { recursive: true });
  const index = {};
  const outputs = {};
  for (let i = 0; i < names.length; i += 1) {
    const t = results[i];
    const values = new Float32Array(t.dataSync());  // float32 (int outputs converted)
    const file = `${safeName(names[i])}.f32`;
    fs.writeFileSync(path.join(args.out, file), Buffer.from(values.buffer));
    const meta = { name: names[i], shape: t.shape, dtype: 'float32', file };
    fs.writeFileSync(path.join(args.out, `${safeName(names[i])}.json`), JSON.stringify(meta));
    index[names[i]] = meta;
    outputs[names[i]] = { shape: t.shape, data: values };
  }
  index._meta = { model: path.resolve(args.model), input: inputName, tfjs: version, backend: tf.getBackend(), seconds };
  fs.writeFileSync(path.join(args.out, 'outputs.json'), JSON.stringify(index, null, 1));
  const decode = args.decode === 'auto'
    ? (names.some((n) => n.startsWith('Identity')) && inputName.startsWith('input_1') ? 'nanodet' : 'none')
    : args.decode;
  if (decode === 'nanodet') {
    const det = decodeNanodet(outputs);
    fs.writeFileSync(path.join(args.out, 'nanodet_detections.json'), JSON.stringify(det));
  }
  tf.dispose([x, ...results]);
  process.stderr.write(`tfjs ${version} ${tf.getBackend()}: ${names.length} outputs in ${seconds.toFixed(1)} s -> ${args.out}\n`);
}

main().catch((err) => {
  process.stderr.write(`${err.stack || err}\n`);
  process.exit(1);
});
