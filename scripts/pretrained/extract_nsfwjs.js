// Turns one TFJS model bundled in the npm package nsfwjs@4.4.0 (base64 JavaScript modules under
// dist/models/<name>/) into the standard TFJS artifact layout: model.json (topology + weights manifest) and one
// binary weight file per manifest group, byte for byte the data the package ships (uint8-quantised).
//
//   node extract_nsfwjs.js <package dir> <model name> <out dir>
//
// Used by scripts/fetch_pretrained.sh; needs only node (no npm dependency).
'use strict';
const fs = require('fs');
const path = require('path');

const [packageDir, modelName, outDir] = process.argv.slice(2);
if (!packageDir || !modelName || !outDir) {
  console.error('usage: node extract_nsfwjs.js <package dir> <model name> <out dir>');
  process.exit(2);
}
const modelDir = path.resolve(packageDir, 'dist', 'models', modelName);
const modelFile = path.join(modelDir, 'model.min.js');
if (!fs.existsSync(modelFile)) {
  console.error(`no model '${modelName}' in ${packageDir}: ${modelFile} does not exist`);
  process.exit(1);
}
const model = require(modelFile);
if (!model.modelTopology || !Array.isArray(model.weightsManifest)) {
  console.error(`${modelFile} does not hold a TFJS model (no modelTopology / weightsManifest)`);
  process.exit(1);
}
fs.mkdirSync(outDir, {recursive: true});
const manifest = [];
model.weightsManifest.forEach((group, g) => {
  const buffers = group.paths.map((p) => {
    const shardFile = path.join(modelDir, `${p}.min.js`);
    const base64 = require(shardFile);
    if (typeof base64 !== 'string') throw new Error(`${shardFile} does not export a base64 string`);
    return Buffer.from(base64, 'base64');
  });
  const bytes = Buffer.concat(buffers);
  let expected = 0;
  for (const w of group.weights) {
    const n = w.shape.reduce((a, b) => a * b, 1);
    const dtype = w.quantization ? w.quantization.dtype : w.dtype;
    const size = {uint8: 1, uint16: 2, float16: 2, float32: 4, int32: 4}[dtype];
    if (!size) throw new Error(`weight ${w.name}: unsupported dtype ${dtype}`);
    expected += n * size;
  }
  if (bytes.length !== expected) {
    throw new Error(`group ${g}: ${bytes.length} bytes decoded, the manifest needs ${expected}`);
  }
  const file = `group${g + 1}.bin`;
  fs.writeFileSync(path.join(outDir, file), bytes);
  manifest.push({paths: [file], weights: group.weights});
});
const out = {
  format: model.format || 'layers-model',
  generatedBy: model.generatedBy || 'keras',
  convertedBy: model.convertedBy || 'unknown',
  modelTopology: model.modelTopology,
  weightsManifest: manifest,
};
fs.writeFileSync(path.join(outDir, 'model.json'), JSON.stringify(out));
console.log(`[extract] ${modelName}: ${manifest.reduce((a, g) => a + g.weights.length, 0)} tensors -> ${outDir}`);
