#!/usr/bin/env bash
# Sets up dpface on a fresh Debian 12 machine (as root, with apt and npm reachable):
#   1. installs the Debian packages, 2. fetches the MediaPipe models and the report page's
#      three.js (and playwright-core for its browser test) from npm into models/,
#   3. configures and builds in build/, 4. builds the default morphable model into models/.
# Idempotent: installed packages, present models and an up-to-date build are left alone.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${DPFACE_BUILD_DIR:-$ROOT/build}"
JOBS="${DPFACE_JOBS:-$(nproc)}"

step() { echo "==== setup: $* ===="; }
fail() { echo "setup: FAILED at step '$1'" >&2; exit 1; }

PACKAGES=(
  build-essential cmake git pkg-config ca-certificates
  libeigen3-dev libceres-dev libopencv-dev libopengv-dev libflann-dev libsqlite3-dev
  libgoogle-glog-dev libgflags-dev libgtest-dev nlohmann-json3-dev zlib1g-dev libtinygltf-dev
  pybind11-dev python3-dev assimp-utils  # the Python module; assimp reads face.glb in a test
  colmap python3 python3-numpy
  chromium  # the report page's browser test (tests/report_page), headless
  slurm-wlm munge  # batch_reconstructor's Slurm executor and its test (a single-node Slurm)
)

step "Debian packages"
missing=()
for package in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" ||
    missing+=("$package")
done
# npm only when there is none: machines may carry a Node.js of their own, which Debian's nodejs/npm
# packages would conflict with.
command -v npm >/dev/null || missing+=(nodejs npm)
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}"
  if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -q || fail "apt-get update"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${missing[@]}" ||
    fail "apt-get install ${missing[*]}"
else
  echo "all packages installed"
fi
command -v colmap >/dev/null || fail "colmap binary (package colmap)"

step "MediaPipe models from npm"
"$ROOT/scripts/fetch_models.sh" || fail "fetch models"

step "three.js, playwright-core and gltf-validator from npm (report page, face.glb tests)"
"$ROOT/scripts/fetch_web.sh" || fail "fetch three.js and playwright-core"

step "configure and build ($BUILD, $JOBS jobs)"
cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null || fail "cmake configure"
cmake --build "$BUILD" -j "$JOBS" || fail "build"

step "morphable models"
MODELS="${DPFACE_MODELS_DIR:-$ROOT/models}"
# The default: the face part of ICT-FaceKit (MIT), committed in assets/ict_face/.
if cmp -s "$ROOT/assets/ict_face/ict_face_model.npz" "$MODELS/default_model.npz"; then
  echo "default model present"
else
  cp "$ROOT/assets/ict_face/ict_face_model.npz" "$MODELS/default_model.npz.tmp" &&
    mv "$MODELS/default_model.npz.tmp" "$MODELS/default_model.npz" || fail "install the default model"
  echo "default model installed: models/default_model.npz"
fi
# The Gaussian-process model (--Models.morphable_model gp), built from the npm models alone.
if [[ -f "$MODELS/gp_model.npz" && "$MODELS/gp_model.npz" -nt "$BUILD/dpface" ]]; then
  echo "gp model present"
elif ! "$BUILD/dpface" model_builder --source gp --output_path "$MODELS/gp_model.npz"; then
  echo "setup: warning: the gp morphable model could not be built" >&2
fi

echo "setup: done. Test with: ctest --test-dir build --output-on-failure"
