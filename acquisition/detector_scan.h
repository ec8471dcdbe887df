// SPDX-License-Identifier: Apache-2.0
// Row scanners of the marker detector: run-length encoding of bright pixels and the moments of
// each run, scalar and SIMD.
#pragma once

#include <cstddef>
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

// Threshold-subtracted moments of one run, in exact integers, with x the image column: for
// the pixels of the run, w = I - t with t the threshold of the pixel's tile.
struct RunMoments {
  int64_t sum_w;
  int64_t sum_wx;
  int64_t sum_wxx;
  int peak;  // Highest pixel level of the run.
};

// The pixels a scan covers and their thresholds. Pixel (x, y) of [x0, x1) x [y0, y1) is
// bright when its level is strictly above levels[ty * tiles_x + tx], its tile being
// tx = (x - x0) / tile_width, ty = (y - y0) / tile_height; a single threshold is one tile as
// large as the region. Levels are in the pixel format's units (0..255 for Mono8, 0..65535 for
// Mono16); a level at or above the top of that range makes its tile dark, a negative one all
// bright. The Mono8 SIMD scans stay at full speed when tile_width is a multiple of 128 (their
// widest block: the block's threshold is looked up as the scan goes); any positive width is
// correct, other widths cost a set-up per tile. Mono8 rows are bytes; Mono16 rows are
// little-endian 16-bit words. Pixels outside the region are never read.
struct ScanRegion {
  const uint8_t* data = nullptr;  // First byte of image row 0.
  std::ptrdiff_t stride_bytes = 0;
  int x0 = 0;
  int x1 = 0;
  int y0 = 0;
  int y1 = 0;
  const int* levels = nullptr;
  int tiles_x = 1;
  int tile_width = 1;
  int tile_height = 1;
};

// Scans rows y_begin, y_begin + 1, ... of `region`: appends each row's runs of bright pixels,
// left to right, to `runs` and their moments to `moments`, and the number of runs of each row
// to `row_counts`, as long as room for one more row ((x1 - x0 + 1) / 2 entries, the most a
// row can have) is left of `capacity` entries. Returns the number of rows scanned. Runs are
// maximal: a run crossing a tile border, bright on both sides by each side's own threshold,
// is one run (its moments use each pixel's own threshold).
using ScanRowsFn = int (*)(const ScanRegion& region, int y_begin, int capacity, PixelRun* runs,
                           RunMoments* moments, int* row_counts);

// The widest path the CPU runs, decided once per process at the first call.
ScanPath BestSupportedPath();
// True when this CPU (and build) can run `path`; kAuto and kScalar always can.
bool PathSupported(ScanPath path);
// The path actually used for a request: kAuto becomes BestSupportedPath(), and a path the CPU
// lacks falls back to the widest supported one below it.
ScanPath ResolvePath(ScanPath requested);

// The scanner of a path (kAuto is resolved first) for Mono8 or Mono16 rows. Every path gives
// exactly the scalar path's runs and moments.
ScanRowsFn Mono8Scanner(ScanPath path);
ScanRowsFn Mono16Scanner(ScanPath path);

}  // namespace detector_scan
}  // namespace mocap::acquisition
