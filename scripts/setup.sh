#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# One set-up for a fresh Debian 12 machine: installs the Debian packages the build needs when
# they are missing (idempotent, quick when all are present), configures and builds into build/.
# Used by both README commands and by .ci/run.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

packages=(
  g++ cmake ninja-build pkg-config
  libeigen3-dev libopencv-dev libceres-dev libtomlplusplus-dev nlohmann-json3-dev
  libspdlog-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev libsqlite3-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  echo "setup: installing missing Debian packages: ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: need root to install packages (run as root or with sudo)" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  # Update the package lists only when an install is needed (and once more if they are stale).
  if ! apt-get install -y --no-install-recommends "${missing[@]}"; then
    apt-get update
    apt-get install -y --no-install-recommends "${missing[@]}"
  fi
fi

# three.js's BVH importer for the BVH import check (tests/apps/bvh_import_test.cc), from the npm
# registry at the version package-lock.json pins. Optional: without Node.js and npm, or without
# the registry, that one check is skipped and says why.
if command -v npm > /dev/null 2>&1 && [ ! -f tests/bvh_import/node_modules/three/package.json ]; then
  if ! npm ci --prefix tests/bvh_import --no-audit --no-fund > /dev/null 2>&1; then
    echo "setup: npm ci in tests/bvh_import failed: the BVH import check will be skipped" >&2
  fi
fi

if [ ! -f build/CMakeCache.txt ]; then
  cmake --preset release
fi
cmake --build --preset release -j "$(nproc)"
