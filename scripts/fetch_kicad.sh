#!/usr/bin/env bash
# Fetches KiCad's 3D component models (Debian bookworm package kicad-packages3d 6.0.10-1, CC-BY-SA-4.0 with the
# KiCad library exception; a few files GPL-3+) and extracts their VRML files only (1.2 GB of the package's 5.5 GB;
# the STEP files are not needed) into
#   ${GIGAPOSE_CACHE:-~/.cache/gigapose}/kicad/3dmodels/<family>.3dshapes/*.wrl
# Texture-less, material-coloured industrial shapes: the T-LESS analogue of the training corpus
# (../shared/docs/training-data.md §4.3; MeshCorpusOptions.kicad_dir, configs/model_candidates/resnet_kicad.json).
# Used by training only. Needs apt-get access to Debian's repositories (no root: `apt-get download`).
#
#   bash scripts/fetch_kicad.sh     # idempotent; prints the folder to put in corpus.kicad_dir
set -euo pipefail
CACHE=${GIGAPOSE_CACHE:-$HOME/.cache/gigapose}
DIR=$CACHE/kicad
VERSION=6.0.10-1
SHA256=e4ee3179c3935885a262e41543a675208ad5b3077d348728cac46f534d01109a   # of kicad-packages3d_6.0.10-1_all.deb from deb.debian.org
OUT=$DIR/3dmodels
mkdir -p "$DIR"
if [ ! -d "$OUT" ]; then
  DEB=$DIR/kicad-packages3d_${VERSION}_all.deb
  if [ ! -f "$DEB" ]; then
    echo "[fetch] apt-get download kicad-packages3d=$VERSION (379 MB)"
    (cd "$DIR" && apt-get download "kicad-packages3d=$VERSION")
  fi
  echo "$SHA256  $DEB" | sha256sum -c --quiet - || { echo "[fetch] $DEB: sha256 mismatch" >&2; exit 1; }
  TMP=$(mktemp -d "$DIR/extract.XXXXXX")
  trap 'rm -rf "$TMP"' EXIT
  echo "[fetch] extracting the .wrl files"
  dpkg-deb --fsys-tarfile "$DEB" | tar -x -C "$TMP" --wildcards '*.wrl'
  mv "$TMP/usr/share/kicad/3dmodels" "$OUT"
fi
echo "[fetch] $(find "$OUT" -name '*.wrl' | wc -l) KiCad models in $OUT"
echo "$OUT"
