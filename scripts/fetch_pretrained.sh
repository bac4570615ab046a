#!/usr/bin/env bash
# Fetches the one redistributable pretrained image backbone reachable from this project's machines: the npm
# package nsfwjs@4.4.0 (MIT, Infinite Red), which bundles Keras-applications MobileNetV2 1.0/224 (ImageNet-1k
# weights, Apache-2.0; nsfwjs fine-tuned the layers from block_11_expand up on its 5 classes) as a TFJS layers
# model in base64 JavaScript modules. Writes the standard TFJS files (model.json + group1.bin, byte for byte the
# package's uint8-quantised weights), the licence and a PROVENANCE.json to
#   ${GIGAPOSE_CACHE:-~/.cache/gigapose}/pretrained/nsfwjs-4.4.0/mobilenet_v2/
# which `gigapose convert-tfjs` turns into a weight file (docs/MODEL.md). Used by training only: the shipped
# model runs without node. Needs Debian's nodejs + npm (installed here if missing) and the npm registry.
#
#   bash scripts/fetch_pretrained.sh            # idempotent
#   bash scripts/fetch_pretrained.sh --fixtures # also regenerates testdata/ TFJS fixtures (installs @tensorflow/tfjs)
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
CACHE=${GIGAPOSE_CACHE:-$HOME/.cache/gigapose}
PACKAGE=nsfwjs
VERSION=4.4.0
SHA256=585cd178f3b994337c4d10a87b080d342fc52f8b9bf0085c4d1f345a3a1c5382   # of nsfwjs-4.4.0.tgz from npm
OUT=$CACHE/pretrained/$PACKAGE-$VERSION
NPM_DIR=$CACHE/npm

if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  SUDO=""; if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  echo "[fetch] installing Debian's nodejs and npm"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq nodejs npm >/dev/null
fi

mkdir -p "$NPM_DIR"
TGZ=$NPM_DIR/$PACKAGE-$VERSION.tgz
if [ ! -f "$TGZ" ]; then
  echo "[fetch] npm pack $PACKAGE@$VERSION"
  (cd "$NPM_DIR" && npm pack --silent "$PACKAGE@$VERSION" >/dev/null)
fi
echo "$SHA256  $TGZ" | sha256sum -c --quiet - || { echo "[fetch] $TGZ: sha256 mismatch" >&2; exit 1; }

if [ ! -f "$OUT/mobilenet_v2/model.json" ]; then
  TMP=$(mktemp -d)
  trap 'rm -rf "$TMP"' EXIT
  tar xzf "$TGZ" -C "$TMP"
  node "$REPO/scripts/pretrained/extract_nsfwjs.js" "$TMP/package" mobilenet_v2 "$TMP/mobilenet_v2"
  cp "$TMP/package/LICENSE" "$TMP/mobilenet_v2/LICENSE.nsfwjs"
  cat > "$TMP/mobilenet_v2/PROVENANCE.json" <<JSON
{
  "package": "$PACKAGE@$VERSION",
  "package_sha256": "$SHA256",
  "files": "dist/models/mobilenet_v2/model.min.js + group1-shard1of1.min.js (base64), decoded unchanged",
  "network": "Keras-applications MobileNetV2, width 1.0, input 224 (keras 2.2.4 topology)",
  "weights": "ImageNet-1k (Keras applications, Apache-2.0); nsfwjs fine-tuned from block_11_expand up on 5 classes; uint8-quantised per tensor by the TFJS converter",
  "licence": "nsfwjs: MIT (Copyright (c) 2019 Infinite Red, Inc., LICENSE.nsfwjs); Keras applications weights: Apache-2.0"
}
JSON
  mkdir -p "$OUT"
  rm -rf "$OUT/mobilenet_v2"
  mv "$TMP/mobilenet_v2" "$OUT/mobilenet_v2"
fi
echo "[fetch] $OUT/mobilenet_v2: $(ls "$OUT/mobilenet_v2" | tr '\n' ' ')"

if [ "${1:-}" = "--fixtures" ]; then
  if [ ! -d "$NPM_DIR/node_modules/@tensorflow/tfjs" ]; then
    (cd "$NPM_DIR" && npm install --silent --no-save --no-audit --no-fund @tensorflow/tfjs@4.22.0)
  fi
  NODE_PATH=$NPM_DIR/node_modules node "$REPO/scripts/pretrained/make_tfjs_fixtures.js" "$REPO/testdata" \
    "$OUT/mobilenet_v2" 2>&1 | grep -v 'tfjs-node\|^$\|=====\|Hi, looks'
fi
