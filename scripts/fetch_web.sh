#!/usr/bin/env bash
# Fetches the report page's browser parts from the npm registry into models/ (git-ignored) and
# checks their sha256. Idempotent: what is present with the right checksum is left alone.
#   three@0.170.0          -> three.module.min.js (inlined into WS/report.html for the 3D view)
#                             and three_examples/{loaders/GLTFLoader.js,utils/BufferGeometryUtils.js}
#                             (face.glb's browser test, tests/gltf/check_glb.mjs)
#   playwright-core@1.66.0 -> node_modules/playwright-core (drives headless Chromium in the
#                             report page's browser test, tests/report_page/check_report.mjs)
#   gltf-validator@2.0.0-dev.3.10 -> node_modules/gltf-validator (Khronos' validator, face.glb's test)
# All come from `npm pack` tarballs (playwright-core and gltf-validator have no dependencies).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MODELS="${DPFACE_MODELS_DIR:-$ROOT/models}"
mkdir -p "$MODELS"

THREE_VERSION=0.170.0
THREE_TARBALL_SHA256=4a608a355dcaba72e0e5383cdc814303f5b6060b43c238cdf6932dceb699238d
THREE_SHA256=08fd7545d13d2c7fb65ab691530a802dafefd638596501854f267d0fb13c39e7
PLAYWRIGHT_VERSION=1.66.0
PLAYWRIGHT_TARBALL_SHA256=48c71e982a7bfa578df2dd534f26aab915d19e85ea7aa931ea550da25ef30890
PLAYWRIGHT_DIR="$MODELS/node_modules/playwright-core"
GLTF_LOADER_SHA256=45139faddd5aaf48ed2d62203d976e5cbd703db1a592de40527f9f6cf58abd44
GEOMETRY_UTILS_SHA256=c25b7930e570e9ec56173cd3b866ec8d2e10016630db3937efb439daf1cedbf6
VALIDATOR_VERSION=2.0.0-dev.3.10
VALIDATOR_TARBALL_SHA256=4e03dbdc3bc0d1342afd5d2d7ae341a7e3474502ccb872b02dbbaddaee0fdec6
VALIDATOR_DIR="$MODELS/node_modules/gltf-validator"

fail() { echo "fetch_web: $*" >&2; exit 1; }
sha() { sha256sum "$1" | cut -d' ' -f1; }

three_present() {
  [[ -f "$MODELS/three.module.min.js" && "$(sha "$MODELS/three.module.min.js")" == "$THREE_SHA256" &&
     -f "$MODELS/three_examples/loaders/GLTFLoader.js" &&
     "$(sha "$MODELS/three_examples/loaders/GLTFLoader.js")" == "$GLTF_LOADER_SHA256" &&
     -f "$MODELS/three_examples/utils/BufferGeometryUtils.js" &&
     "$(sha "$MODELS/three_examples/utils/BufferGeometryUtils.js")" == "$GEOMETRY_UTILS_SHA256" ]]
}
# The unpacked package records the tarball it came from.
playwright_present() { [[ -f "$PLAYWRIGHT_DIR/.tarball_sha256" && "$(cat "$PLAYWRIGHT_DIR/.tarball_sha256")" == "$PLAYWRIGHT_TARBALL_SHA256" ]]; }

validator_present() { [[ -f "$VALIDATOR_DIR/.tarball_sha256" && "$(cat "$VALIDATOR_DIR/.tarball_sha256")" == "$VALIDATOR_TARBALL_SHA256" ]]; }

if three_present && playwright_present && validator_present; then
  echo "fetch_web: three.js, playwright-core and gltf-validator present in $MODELS"
  exit 0
fi

command -v npm >/dev/null || fail "npm not found (apt-get install npm)"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

if ! three_present; then
  (cd "$WORK" && npm pack --silent "three@$THREE_VERSION" >/dev/null) || fail "npm pack three failed"
  [[ "$(sha "$WORK/three-$THREE_VERSION.tgz")" == "$THREE_TARBALL_SHA256" ]] ||
    fail "sha256 mismatch for three-$THREE_VERSION.tgz"
  tar xzf "$WORK/three-$THREE_VERSION.tgz" -C "$WORK" package/build/three.module.min.js
  [[ "$(sha "$WORK/package/build/three.module.min.js")" == "$THREE_SHA256" ]] ||
    fail "sha256 mismatch for three.module.min.js"
  mv "$WORK/package/build/three.module.min.js" "$MODELS/three.module.min.js.tmp"
  mv "$MODELS/three.module.min.js.tmp" "$MODELS/three.module.min.js"
  for file in loaders/GLTFLoader.js:$GLTF_LOADER_SHA256 utils/BufferGeometryUtils.js:$GEOMETRY_UTILS_SHA256; do
    name=${file%%:*}
    tar xzf "$WORK/three-$THREE_VERSION.tgz" -C "$WORK" "package/examples/jsm/$name"
    [[ "$(sha "$WORK/package/examples/jsm/$name")" == "${file#*:}" ]] || fail "sha256 mismatch for $name"
    mkdir -p "$MODELS/three_examples/$(dirname "$name")"
    mv "$WORK/package/examples/jsm/$name" "$MODELS/three_examples/$name.tmp"
    mv "$MODELS/three_examples/$name.tmp" "$MODELS/three_examples/$name"
  done
fi

# An npm package unpacked whole into DIR, recording the tarball it came from.
unpack_package() {  # name version tarball_sha256 dir
  (cd "$WORK" && npm pack --silent "$1@$2" >/dev/null) || fail "npm pack $1 failed"
  [[ "$(sha "$WORK/$1-$2.tgz")" == "$3" ]] || fail "sha256 mismatch for $1-$2.tgz"
  mkdir -p "$WORK/$1"
  tar xzf "$WORK/$1-$2.tgz" -C "$WORK/$1"
  echo "$3" >"$WORK/$1/package/.tarball_sha256"
  mkdir -p "$MODELS/node_modules"
  rm -rf "$4.tmp" "$4"
  mv "$WORK/$1/package" "$4.tmp"
  mv "$4.tmp" "$4"
}
playwright_present || unpack_package playwright-core "$PLAYWRIGHT_VERSION" "$PLAYWRIGHT_TARBALL_SHA256" "$PLAYWRIGHT_DIR"
validator_present || unpack_package gltf-validator "$VALIDATOR_VERSION" "$VALIDATOR_TARBALL_SHA256" "$VALIDATOR_DIR"
echo "fetch_web: three.js, playwright-core and gltf-validator written to $MODELS"
