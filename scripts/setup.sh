#!/usr/bin/env bash
# Install causalnav and everything it needs on a fresh Debian/Ubuntu machine (CPU, no display).
#   - Mesa's EGL/OSMesa libraries so MuJoCo renders offscreen,
#   - torch 2.13.0 first (on this project's machines that is the CPU wheel on disk; elsewhere set
#     TORCH_SPEC, e.g. TORCH_SPEC="torch --index-url https://download.pytorch.org/whl/cu124"),
#   - Chromium (headless; the tests check that the report renders),
#   - the package itself, editable, with its test tools, Ray (--ray-address), the Cosys-AirSim
#     client (the AirSim backend's tests talk to a stand-in simulator through it) and the
#     documentation tools (mkdocs, its Material theme, mkdocstrings),
#   - the LTC cell's and the keypoint head's C++ kernels, compiled once.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" != "0" ] && command -v sudo >/dev/null; then SUDO="sudo"; fi
if command -v apt-get >/dev/null; then
  missing=""
  for pkg in libegl1 libgl1-mesa-dri libosmesa6 chromium; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing="$missing $pkg"
  done
  if [ -n "$missing" ]; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing
  fi
fi
PY=${PYTHON:-python3}
$PY -m pip install -q ${TORCH_SPEC:-torch==2.13.0}
$PY -m pip install -q -e ".[dev,cluster,airsim,docs]"
# Build the C++ kernels (LTC cell, keypoint head) now (~3 s, cached in ~/.cache/causalnav) rather than in the
# first training run; without a compiler the cells fall back to PyTorch and this says so.
$PY -c 'from causalnav.models.cells.ltc_kernel import kernel_available as k; print("LTC kernel:", "built" if k() else "not available, the PyTorch path is used")'
$PY -c 'from causalnav.models.keypoint_kernel import kernel_available as k; print("keypoint kernel:", "built" if k() else "not available, the PyTorch ops are used")'
echo "causalnav installed: $($PY -c 'import causalnav; print(causalnav.code_version())')"
