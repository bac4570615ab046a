// Writes the TFJS parity fixtures of the MobileNetV2 converter test (src/gigapose/nn/tfjs_mobilenet_test.cc).
//
//   NODE_PATH=<dir with @tensorflow/tfjs> node make_tfjs_fixtures.js <out testdata dir> [<nsfwjs model dir>]
//
// 1. tfjs_mobilenet_v2_tiny/: a MobileNetV2 built with TFJS layers under the Keras-applications layer names
//    (width multiplier 0.35, all 17 inverted-residual blocks, random weights and BatchNorm statistics),
//    uint8-quantised per tensor as nsfwjs ships its models (value = min + scale * q), saved as model.json +
//    group1.bin; TFJS then reloads those files and its outputs at several layers on a fixed input are stored.
// 2. nsfwjs_mobilenet_v2_outputs/ (when the nsfwjs model dir is given, see scripts/fetch_pretrained.sh): the real
//    model's outputs at the layers a gigapose F_ae may cut at, on the same kind of fixed input. The weights
//    themselves are not stored in the repository; the test reads them from the fetched copy.
// Files: cases.json (input and outputs: file, shape NHWC, layer), raw little-endian float32 .f32 files.
// TFJS runs on its pure-JS CPU backend, so the numbers do not depend on native code.
'use strict';
const fs = require('fs');
const path = require('path');
const tf = require('@tensorflow/tfjs');

const [outRoot, nsfwjsDir] = process.argv.slice(2);
if (!outRoot) {
  console.error('usage: node make_tfjs_fixtures.js <out dir> [<nsfwjs mobilenet_v2 dir>]');
  process.exit(2);
}

// Deterministic uniform numbers in [0, 1) (mulberry32).
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

function makeDivisible(v, divisor = 8) {
  let n = Math.max(divisor, Math.floor((v + divisor / 2) / divisor) * divisor);
  if (n < 0.9 * v) n += divisor;
  return n;
}

// Keras-applications MobileNetV2 (keras_applications/mobilenet_v2.py) up to block_16_project_BN.
function buildMobileNetV2(alpha) {
  const input = tf.input({shape: [null, null, 3], name: 'input_1'});
  const bn = (name) => tf.layers.batchNormalization({epsilon: 1e-3, momentum: 0.999, name});
  const relu6 = (name) => tf.layers.reLU({maxValue: 6, name});
  let x = tf.layers.zeroPadding2d({padding: [[0, 1], [0, 1]], name: 'Conv1_pad'}).apply(input);
  x = tf.layers.conv2d({filters: makeDivisible(32 * alpha), kernelSize: 3, strides: 2, padding: 'valid',
                        useBias: false, name: 'Conv1'}).apply(x);
  x = relu6('Conv1_relu').apply(bn('bn_Conv1').apply(x));
  const blocks = [[16, 1, 1], [24, 2, 6], [24, 1, 6], [32, 2, 6], [32, 1, 6], [32, 1, 6], [64, 2, 6], [64, 1, 6],
                  [64, 1, 6], [64, 1, 6], [96, 1, 6], [96, 1, 6], [96, 1, 6], [160, 2, 6], [160, 1, 6],
                  [160, 1, 6], [320, 1, 6]];
  blocks.forEach(([filters, stride, expansion], id) => {
    const inChannels = x.shape[3];
    const out = makeDivisible(Math.floor(filters * alpha));
    const prefix = id ? `block_${id}_` : 'expanded_conv_';
    const inputs = x;
    if (id) {
      x = tf.layers.conv2d({filters: expansion * inChannels, kernelSize: 1, padding: 'same', useBias: false,
                            name: prefix + 'expand'}).apply(x);
      x = relu6(prefix + 'expand_relu').apply(bn(prefix + 'expand_BN').apply(x));
    }
    if (stride === 2) x = tf.layers.zeroPadding2d({padding: [[0, 1], [0, 1]], name: prefix + 'pad'}).apply(x);
    x = tf.layers.depthwiseConv2d({kernelSize: 3, strides: stride, padding: stride === 1 ? 'same' : 'valid',
                                   useBias: false, name: prefix + 'depthwise'}).apply(x);
    x = relu6(prefix + 'depthwise_relu').apply(bn(prefix + 'depthwise_BN').apply(x));
    x = tf.layers.conv2d({filters: out, kernelSize: 1, padding: 'same', useBias: false,
                          name: prefix + 'project'}).apply(x);
    x = bn(prefix + 'project_BN').apply(x);
    if (inChannels === out && stride === 1) x = tf.layers.add({name: prefix + 'add'}).apply([inputs, x]);
  });
  return tf.model({inputs: input, outputs: x, name: 'mobilenet_v2_tiny'});
}

// Random weights (He-normal-like kernels, BatchNorm statistics away from identity) set into the model.
function randomizeWeights(model, seed) {
  const u = rng(seed);
  const normal = () => Math.sqrt(-2 * Math.log(u() + 1e-12)) * Math.cos(2 * Math.PI * u());
  for (const layer of model.layers) {
    const weights = layer.getWeights();
    if (!weights.length) continue;
    const values = layer.weights.map((w, i) => {
      const shape = weights[i].shape;
      const n = shape.reduce((a, b) => a * b, 1);
      const data = new Float32Array(n);
      const name = w.name.split('/').pop();
      if (name === 'kernel' || name === 'depthwise_kernel') {
        const fanIn = name === 'kernel' ? shape[0] * shape[1] * shape[2] : shape[0] * shape[1];
        for (let k = 0; k < n; ++k) data[k] = normal() * Math.sqrt(2 / fanIn);
      } else if (name === 'gamma') {
        for (let k = 0; k < n; ++k) data[k] = 0.5 + u();
      } else if (name === 'beta' || name === 'moving_mean') {
        for (let k = 0; k < n; ++k) data[k] = u() - 0.5;
      } else if (name === 'moving_variance') {
        for (let k = 0; k < n; ++k) data[k] = 0.3 + 1.5 * u();
      } else {
        throw new Error(`unexpected weight ${w.name}`);
      }
      return tf.tensor(data, shape);
    });
    layer.setWeights(values);
  }
}

// uint8 affine quantisation per tensor, as the TFJS converter writes it (value = min + scale * q).
function quantizedArtifacts(model) {
  const topology = model.toJSON(null, false);
  const specs = [];
  const chunks = [];
  for (const w of model.weights) {
    const v = w.read().dataSync();
    let min = Infinity, max = -Infinity;
    for (const x of v) { min = Math.min(min, x); max = Math.max(max, x); }
    const scale = max > min ? (max - min) / 255 : 1;
    const q = new Uint8Array(v.length);
    for (let k = 0; k < v.length; ++k) q[k] = Math.max(0, Math.min(255, Math.round((v[k] - min) / scale)));
    specs.push({name: w.originalName, shape: w.shape, dtype: 'float32', quantization: {min, scale, dtype: 'uint8'}});
    chunks.push(Buffer.from(q.buffer));
  }
  return {topology, specs, bytes: Buffer.concat(chunks)};
}

async function loadLayersModel(topology, specs, bytes, outputLayer) {
  const topo = JSON.parse(JSON.stringify(topology));
  const cfg = topo.model_config ? topo.model_config.config : topo.config;
  const end = cfg.layers.findIndex((l) => l.name === outputLayer);
  if (end < 0) throw new Error(`no layer ${outputLayer}`);
  cfg.layers = cfg.layers.slice(0, end + 1);
  cfg.output_layers = [[outputLayer, 0, 0]];
  cfg.layers[0].config.batch_input_shape = [null, null, null, 3];
  const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.length);
  return tf.loadLayersModel(tf.io.fromMemory({modelTopology: topo, weightSpecs: specs, weightData: data}),
                            {strict: false});
}

// A smooth, fully determined test image in [-1, 1] (the Keras MobileNetV2 input range) plus some texture.
function fixedInput(size, seed) {
  const u = rng(seed);
  const data = new Float32Array(size * size * 3);
  for (let y = 0; y < size; ++y) {
    for (let x = 0; x < size; ++x) {
      for (let c = 0; c < 3; ++c) {
        const v = 0.6 * Math.sin(0.21 * x * (c + 1) + 0.13 * y) + 0.3 * Math.cos(0.17 * y * (c + 2)) +
                  0.1 * (2 * u() - 1);
        data[(y * size + x) * 3 + c] = Math.max(-1, Math.min(1, v));
      }
    }
  }
  return data;
}

function writeF32(file, data) {
  fs.writeFileSync(file, Buffer.from(new Float32Array(data).buffer));
}

async function writeCases(dir, topology, specs, bytes, layers, size, source) {
  fs.mkdirSync(dir, {recursive: true});
  const input = fixedInput(size, 7);
  writeF32(path.join(dir, 'input.f32'), input);
  const cases = {source, tfjs_version: tf.version.tfjs, input: {file: 'input.f32', shape: [1, size, size, 3]},
                 outputs: []};
  for (const layer of layers) {
    const model = await loadLayersModel(topology, specs, bytes, layer);
    const y = model.predict(tf.tensor(input, [1, size, size, 3]));
    const file = `${layer}.f32`;
    writeF32(path.join(dir, file), await y.data());
    cases.outputs.push({layer, file, shape: y.shape});
  }
  fs.writeFileSync(path.join(dir, 'cases.json'), JSON.stringify(cases, null, 1));
  console.log(`[fixtures] ${dir}: ${layers.length} outputs`);
}

(async () => {
  await tf.setBackend('cpu');
  // 1. The tiny random model, stored whole.
  const tiny = buildMobileNetV2(0.35);
  randomizeWeights(tiny, 2024);
  const art = quantizedArtifacts(tiny);
  const tinyDir = path.join(outRoot, 'tfjs_mobilenet_v2_tiny');
  fs.mkdirSync(tinyDir, {recursive: true});
  fs.writeFileSync(path.join(tinyDir, 'group1.bin'), art.bytes);
  fs.writeFileSync(path.join(tinyDir, 'model.json'), JSON.stringify({
    format: 'layers-model', generatedBy: 'gigapose scripts/pretrained/make_tfjs_fixtures.js',
    convertedBy: `TensorFlow.js ${tf.version.tfjs}`, modelTopology: art.topology,
    weightsManifest: [{paths: ['group1.bin'], weights: art.specs}]}));
  await writeCases(tinyDir, art.topology, art.specs, art.bytes,
                   ['expanded_conv_project_BN', 'block_2_add', 'block_5_add', 'block_12_add', 'block_13_project_BN',
                    'block_16_project_BN'], 64, 'random MobileNetV2 (alpha 0.35), seed 2024');
  // 2. The real model's outputs (weights not stored).
  if (nsfwjsDir) {
    const j = JSON.parse(fs.readFileSync(path.join(nsfwjsDir, 'model.json')));
    const bytes = Buffer.concat(j.weightsManifest.map((g) => Buffer.concat(
        g.paths.map((p) => fs.readFileSync(path.join(nsfwjsDir, p))))));
    const specs = [].concat(...j.weightsManifest.map((g) => g.weights));
    await writeCases(path.join(outRoot, 'nsfwjs_mobilenet_v2_outputs'), j.modelTopology, specs, bytes,
                     ['block_9_add', 'block_12_add', 'block_13_project_BN'], 64,
                     'nsfwjs@4.4.0 dist/models/mobilenet_v2 (Keras MobileNetV2 1.0/224)');
  }
})().catch((e) => { console.error(e); process.exit(1); });
