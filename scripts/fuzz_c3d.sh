#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Builds the C3D reader's libFuzzer target with clang (in build-fuzz/) and runs it.
# Usage: scripts/fuzz_c3d.sh [SECONDS]   (default 600)
# Inputs are capped at 32 KiB (-max_len): enough for every seed's header, parameter section and
# first frames, and small inputs keep the run fast.
# Corpus: build-fuzz/fuzz/c3d_corpus (seeded from ../shared/data/c3d/ when present);
# crash inputs: build-fuzz/fuzz/c3d_crashes/; log: build-fuzz/fuzz/c3d_fuzz.log.
set -euo pipefail

seconds="${1:-600}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${root}/build-fuzz"
work="${build}/fuzz"
corpus="${work}/c3d_corpus"
crashes="${work}/c3d_crashes"
seeds="${root}/../shared/data/c3d"

for tool in clang clang++ cmake ninja; do
  if ! command -v "${tool}" >/dev/null; then
    echo "fuzz_c3d.sh: '${tool}' not found (apt-get install clang cmake ninja-build)" >&2
    exit 1
  fi
done

CC=clang CXX=clang++ cmake -S "${root}" -B "${build}" -G Ninja \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMOCAP_BUILD_FUZZERS=ON -DMOCAP_BUILD_TESTS=OFF >/dev/null
ninja -C "${build}" fuzz_c3d_reader

mkdir -p "${corpus}" "${crashes}"
if [[ -d "${seeds}" ]]; then
  count=0
  while IFS= read -r -d '' file; do
    cp -f "${file}" "${corpus}/seed_$(basename "$(dirname "${file}")")_$(basename "${file}")"
    count=$((count + 1))
  done < <(find "${seeds}" -name '*.c3d' -print0)
  echo "fuzz_c3d.sh: seeded ${count} files from ${seeds}"
else
  echo "fuzz_c3d.sh: ${seeds} not found; running without seed files"
fi

echo "fuzz_c3d.sh: fuzzing for ${seconds} s (log: ${work}/c3d_fuzz.log)"
status=0
"${build}/bin/fuzz_c3d_reader" "${corpus}" -max_total_time="${seconds}" -max_len=32768 \
  -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="${crashes}/" \
  >"${work}/c3d_fuzz.log" 2>&1 || status=$?

grep -E '^#[0-9]+[[:space:]]+(INITED|DONE)' "${work}/c3d_fuzz.log" | tail -n 3 || true
grep -E '^stat::' "${work}/c3d_fuzz.log" || true
findings=$(find "${crashes}" -type f | wc -l)
echo "fuzz_c3d.sh: corpus $(find "${corpus}" -type f | wc -l) inputs; ${findings} finding(s) in ${crashes}"
if [[ ${status} -ne 0 ]]; then
  echo "fuzz_c3d.sh: the fuzzer stopped with status ${status}; see ${work}/c3d_fuzz.log" >&2
  grep -E 'ERROR|SUMMARY|Test unit written' "${work}/c3d_fuzz.log" >&2 || true
fi
exit "${status}"
