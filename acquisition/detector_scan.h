// SPDX-License-Identifier: Apache-2.0
// Row scanners of the marker detector: run-length encoding of bright pixels, scalar and SIMD.
#pragma once

#include <cstdint>

namespace mocap::acquisition {

// Which row scanner the detector uses. kAuto takes the widest one the CPU supports; the others
// exist so tests can hold every path against the scalar one.
enum class ScanPath : uint8_t {
  kAuto = 0,
  kScalar = 1,
  kSse2 = 2,
  kAvx2 = 3,
};

const char* ScanPathName(ScanPath path);

namespace detector_scan {

// A run of bright pixels [x_begin, x_end) of one row.
struct PixelRun {
  int x_begin;
  int x_end;
};

// Writes the runs of pixels strictly above `threshold` among pixels [x0, x1) of `row` to
// `runs`, left to right, and returns how many. `runs` must hold (x1 - x0 + 1) / 2 runs, the
// most a row can have. Mono8 rows are bytes; Mono16 rows are little-endian 16-bit words.
// Pixels outside [x0, x1) are never read.
using ScanRowFn = int (*)(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs);

// The widest path the CPU runs, decided once per process at the first call.
ScanPath BestSupportedPath();
// True when this CPU (and build) can run `path`; kAuto and kScalar always can.
bool PathSupported(ScanPath path);
// The path actually used for a request: kAuto becomes BestSupportedPath(), and a path the CPU
// lacks falls back to the widest supported one below it.
ScanPath ResolvePath(ScanPath requested);

// The scanner of a resolved path (not kAuto) for Mono8 or Mono16 rows.
ScanRowFn Mono8Scanner(ScanPath path);
ScanRowFn Mono16Scanner(ScanPath path);

}  // namespace detector_scan
}  // namespace mocap::acquisition
