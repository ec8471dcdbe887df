// SPDX-License-Identifier: Apache-2.0
// Row scanners of the marker detector: scalar, SSE2 and AVX2 run-length encoding of bright
// pixels with the moments of each run.
#include "acquisition/detector_scan.h"

#include <algorithm>
#include <cstddef>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MOCAP_DETECTOR_SCAN_X86 1
#else
#define MOCAP_DETECTOR_SCAN_X86 0
#endif

namespace mocap::acquisition {

const char* ScanPathName(ScanPath path) {
  switch (path) {
    case ScanPath::kAuto:
      return "auto";
    case ScanPath::kScalar:
      return "scalar";
    case ScanPath::kSse2:
      return "sse2";
    case ScanPath::kAvx2:
      return "avx2";
  }
  return "unknown";
}

namespace detector_scan {
namespace {

// The thresholds of one row of a scan, one per tile: pixel x of a scan over [x0, x1) is
// compared with levels[(x - x0) / tile_width].
struct RowThresholds {
  const int* levels;
  int tile_width;
};

constexpr int kMono8Max = 255;
constexpr int kMono16Max = 65535;

inline int Mono8At(const uint8_t* row, int x) { return row[x]; }
inline int Mono16At(const uint8_t* row, int x) {
  return static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8);
}

// State of a row scan carried from block to block and tile to tile: whether the last pixel
// seen was bright and, if so, where its run began and the moments of its pixels so far. Each
// scanner keeps it in a local variable so that it lives in registers.
struct ScanState {
  bool in_run = false;
  int run_begin = 0;
  int count = 0;
  RunMoments open{0, 0, 0, 0};
};

inline void CloseRun(int x_end, PixelRun* runs, RunMoments* moments, ScanState* state) {
  runs[state->count] = PixelRun{state->run_begin, x_end};
  moments[state->count] = state->open;
  ++state->count;
  state->open = RunMoments{0, 0, 0, 0};
  state->in_run = false;
}

// Pixel-by-pixel scan of [x, x1) against one threshold (any int): the scalar path, the
// reference every other path must reproduce exactly, and the tail of the SIMD ones.
template <int (*kRead)(const uint8_t*, int)>
inline void ScanScalar(const uint8_t* row, int x, int x1, int threshold, PixelRun* runs,
                       RunMoments* moments, ScanState* state) {
  for (; x < x1; ++x) {
    const int value = kRead(row, x);
    if (value > threshold) {
      if (!state->in_run) {
        state->run_begin = x;
        state->in_run = true;
      }
      const int64_t w = value - threshold;
      state->open.sum_w += w;
      state->open.sum_wx += w * x;
      state->open.sum_wxx += w * x * x;
      state->open.peak = std::max(state->open.peak, value);
    } else if (state->in_run) {
      CloseRun(x, runs, moments, state);
    }
  }
}

// Turns the bright mask of one block of kBlock pixels starting at column x (bit i = pixel
// x + i) into runs. A boundary lies where a pixel differs from its left neighbour, so the set
// bits of mask ^ (mask << 1 | in_run) are the boundaries, alternately run starts and run ends;
// all-dark blocks outside a run have none. Each stretch of a run inside the block, lanes
// [first, last), is handed to add_piece(first, last, &moments) while the block's pixels are
// still in registers (the path-specific SIMD part).
template <int kBlock, typename AddPiece>
inline void WalkBlock(uint32_t mask, int x, PixelRun* runs, RunMoments* moments, ScanState* state,
                      const AddPiece& add_piece) {
  constexpr uint64_t kBlockBits = (uint64_t{1} << kBlock) - 1;
  uint64_t boundaries =
      (mask ^ ((static_cast<uint64_t>(mask) << 1) | (state->in_run ? 1u : 0u))) & kBlockBits;
  int first = 0;  // Lane where the open run entered this block.
  while (boundaries != 0) {
    const int offset = __builtin_ctzll(boundaries);
    if (state->in_run) {
      add_piece(first, offset, &state->open);
      CloseRun(x + offset, runs, moments, state);
    } else {
      state->run_begin = x + offset;
      state->in_run = true;
      first = offset;
    }
    boundaries &= boundaries - 1;
  }
  if (state->in_run) add_piece(first, kBlock, &state->open);
}

// Walks the tiles of a row for a scanner: Next() gives the next tile to scan and its
// threshold, and settles on the way the tiles whose threshold is at or above the top level
// (all dark: no pixel is read). A negative threshold makes a tile all bright; the SIMD scans
// hand such tiles to ScanScalar (their compares would wrap). The run state carries across tile
// borders, so runs stay maximal. No intrinsics: it inlines into every path's scanner.
template <int kMaxLevel>
class TileCursor {
 public:
  TileCursor(int x0, int x1, RowThresholds thresholds)
      : x_(x0),
        x1_(x1),
        tile_width_(std::max(1, thresholds.tile_width)),
        level_(thresholds.levels) {}

  bool Next(PixelRun* runs, RunMoments* moments, ScanState* state, int* begin, int* end,
            int* threshold) {
    while (x_ < x1_) {
      const int tile_begin = x_;
      const int tile_end = x1_ - x_ <= tile_width_ ? x1_ : x_ + tile_width_;
      const int level = *level_++;
      x_ = tile_end;
      if (level >= kMaxLevel) {
        if (state->in_run) CloseRun(tile_begin, runs, moments, state);
        continue;
      }
      *begin = tile_begin;
      *end = tile_end;
      *threshold = level;
      return true;
    }
    return false;
  }

 private:
  int x_;
  int x1_;
  int tile_width_;
  const int* level_;
};

inline int Finish(int x1, PixelRun* runs, RunMoments* moments, ScanState* state) {
  if (state->in_run) CloseRun(x1, runs, moments, state);
  return state->count;
}

template <int (*kRead)(const uint8_t*, int), int kMaxLevel>
int ScanRowScalar(const uint8_t* row, int x0, int x1, RowThresholds thresholds, PixelRun* runs,
                  RunMoments* moments) {
  ScanState state;
  TileCursor<kMaxLevel> tiles(x0, x1, thresholds);
  int x = 0, end = 0, threshold = 0;
  while (tiles.Next(runs, moments, &state, &x, &end, &threshold)) {
    ScanScalar<kRead>(row, x, end, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

#if MOCAP_DETECTOR_SCAN_X86

// The SIMD moments of a stretch of a run, lanes [first, last) of one block whose weights
// w = I - t (zero for dark pixels: saturating subtraction) are in registers. Inside the block
// the column is taken relative to the block's first pixel (lane i), so the products w i and
// w i^2 fit 16-bit multiply-adds with 32-bit sums; the block's sums are then moved to image
// columns in 64-bit integers: with b the column of lane 0, sum w x = b S0 + S1 and
// sum w x^2 = b^2 S0 + 2 b S1 + S2. Exact integers, so every path gives the scalar sums.

// 64 bytes of ones then 64 of zeros: the bytes from kLaneMask + 64 - n have their first n
// set, a lane mask without compares.
alignas(64) constexpr uint8_t kLaneMask[128] = {
    0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
    0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
    0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
    0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};

inline __m128i FirstBytes128(int n, int skip = 0) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(kLaneMask + 64 - n + skip));
}
// Bytes [first, last) of bytes skip .. skip + 15 of a lane mask.
inline __m128i KeepBytes128(int first, int last, int skip = 0) {
  return _mm_andnot_si128(FirstBytes128(first, skip), FirstBytes128(last, skip));
}

// The run's peak after a stretch whose largest weight is peak_w: a stretch can be empty (a
// run ending at the first pixel of a block), and then it has no peak of its own.
inline int PeakOf(int peak, int threshold, int peak_w) {
  return std::max(peak, peak_w > 0 ? threshold + peak_w : 0);
}

// Adds the block totals {S0, S1, S2} (lanes 0..2 of `totals`) at block column `base`.
inline void AddBlockSums(__m128i totals, int64_t base, RunMoments* moments) {
  const int64_t s0 = _mm_cvtsi128_si32(totals);
  const int64_t s1 = _mm_cvtsi128_si32(_mm_srli_si128(totals, 4));
  const int64_t s2 = _mm_cvtsi128_si32(_mm_srli_si128(totals, 8));
  moments->sum_w += s0;
  moments->sum_wx += base * s0 + s1;
  moments->sum_wxx += base * base * s0 + 2 * base * s1 + s2;
}

// Lane totals of three vectors of four 32-bit sums: {S0, S1, S2} in lanes 0..2.
inline __m128i SumLanes3(__m128i s0, __m128i s1, __m128i s2) {
  const __m128i zero = _mm_setzero_si128();
  const __m128i s01 = _mm_add_epi32(_mm_unpacklo_epi32(s0, s1), _mm_unpackhi_epi32(s0, s1));
  const __m128i s2z = _mm_add_epi32(_mm_unpacklo_epi32(s2, zero), _mm_unpackhi_epi32(s2, zero));
  return _mm_add_epi32(_mm_unpacklo_epi64(s01, s2z), _mm_unpackhi_epi64(s01, s2z));
}

// 16 Mono8 pixels: bytes widened to 16 bits for _mm_madd_epi16 (largest pair sum
// 255 (225 + 196)).
struct Mono8Sse2Piece {
  __m128i w;
  int x;
  int threshold;
  void operator()(int first, int last, RunMoments* moments) const {
    const __m128i zero = _mm_setzero_si128();
    const __m128i ones = _mm_set1_epi16(1);
    const __m128i kept = _mm_and_si128(w, KeepBytes128(first, last));
    const __m128i w_lo = _mm_unpacklo_epi8(kept, zero);
    const __m128i w_hi = _mm_unpackhi_epi8(kept, zero);
    const __m128i s0 = _mm_add_epi32(_mm_madd_epi16(w_lo, ones), _mm_madd_epi16(w_hi, ones));
    const __m128i s1 =
        _mm_add_epi32(_mm_madd_epi16(w_lo, _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7)),
                      _mm_madd_epi16(w_hi, _mm_setr_epi16(8, 9, 10, 11, 12, 13, 14, 15)));
    const __m128i s2 =
        _mm_add_epi32(_mm_madd_epi16(w_lo, _mm_setr_epi16(0, 1, 4, 9, 16, 25, 36, 49)),
                      _mm_madd_epi16(w_hi, _mm_setr_epi16(64, 81, 100, 121, 144, 169, 196, 225)));
    AddBlockSums(SumLanes3(s0, s1, s2), x, moments);
    __m128i peak = _mm_max_epu8(kept, _mm_srli_si128(kept, 8));
    peak = _mm_max_epu8(peak, _mm_srli_si128(peak, 4));
    peak = _mm_max_epu8(peak, _mm_srli_si128(peak, 2));
    peak = _mm_max_epu8(peak, _mm_srli_si128(peak, 1));
    moments->peak = PeakOf(moments->peak, threshold, _mm_cvtsi128_si32(peak) & 0xFF);
  }
};

// 16 Mono16 pixels in two vectors of 8 words. A weight may need all 16 bits, too many for the
// signed multiply-add: its two bytes are multiplied apart and recombined, w = 256 high + low
// (largest total 65535 x 1240 < 2^31).
struct Mono16Sse2Piece {
  __m128i w_lo;  // Pixels 0..7.
  __m128i w_hi;  // Pixels 8..15.
  int x;
  int threshold;
  void operator()(int first, int last, RunMoments* moments) const {
    const __m128i ones = _mm_set1_epi16(1);
    const __m128i low_byte = _mm_set1_epi16(0xFF);
    const __m128i lo = _mm_and_si128(w_lo, KeepBytes128(2 * first, 2 * last));
    const __m128i hi = _mm_and_si128(w_hi, KeepBytes128(2 * first, 2 * last, 16));
    const auto sums = [&](__m128i factor_lo, __m128i factor_hi) {
      const __m128i low = _mm_add_epi32(_mm_madd_epi16(_mm_and_si128(lo, low_byte), factor_lo),
                                        _mm_madd_epi16(_mm_and_si128(hi, low_byte), factor_hi));
      const __m128i high = _mm_add_epi32(_mm_madd_epi16(_mm_srli_epi16(lo, 8), factor_lo),
                                         _mm_madd_epi16(_mm_srli_epi16(hi, 8), factor_hi));
      return _mm_add_epi32(low, _mm_slli_epi32(high, 8));
    };
    const __m128i s0 = sums(ones, ones);
    const __m128i s1 =
        sums(_mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7), _mm_setr_epi16(8, 9, 10, 11, 12, 13, 14, 15));
    const __m128i s2 = sums(_mm_setr_epi16(0, 1, 4, 9, 16, 25, 36, 49),
                            _mm_setr_epi16(64, 81, 100, 121, 144, 169, 196, 225));
    AddBlockSums(SumLanes3(s0, s1, s2), x, moments);
    // SSE2 has only the signed word maximum: bias the weights into signed order.
    const __m128i bias = _mm_set1_epi16(static_cast<short>(0x8000));
    __m128i peak = _mm_max_epi16(_mm_xor_si128(lo, bias), _mm_xor_si128(hi, bias));
    peak = _mm_max_epi16(peak, _mm_srli_si128(peak, 8));
    peak = _mm_max_epi16(peak, _mm_srli_si128(peak, 4));
    peak = _mm_max_epi16(peak, _mm_srli_si128(peak, 2));
    const int peak_w = (_mm_cvtsi128_si32(peak) & 0xFFFF) ^ 0x8000;
    moments->peak = PeakOf(moments->peak, threshold, peak_w);
  }
};

// Sums of byte products in 32-bit lanes: the weights (unsigned) times signed factors.
__attribute__((target("avx2"))) inline __m256i ByteDot(__m256i weights, __m256i factors) {
  return _mm256_madd_epi16(_mm256_maddubs_epi16(weights, factors), _mm256_set1_epi16(1));
}

// 32 Mono8 pixels with the instructions AVX2 machines add: byte multiply-adds
// (_mm256_maddubs_epi16: the weight unsigned, the lane factor signed) need no widening,
// horizontal adds reduce the sums and _mm_minpos_epu16 the peak. i^2 (up to 961) is split
// into 32 (i^2 >> 5) + (i^2 & 31) so each byte pair sum stays under 2^15: 255 (31 + 31).
struct Mono8Avx2Piece {
  __m256i w;
  int x;
  int threshold;
  __attribute__((target("avx2"))) void operator()(int first, int last, RunMoments* moments) const {
    const __m256i keep = _mm256_andnot_si256(
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLaneMask + 64 - first)),
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLaneMask + 64 - last)));
    const __m256i kept = _mm256_and_si256(w, keep);
    const __m256i s0 = ByteDot(kept, _mm256_set1_epi8(1));
    const __m256i s1 =
        ByteDot(kept, _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17,
                                       18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31));
    const __m256i s2 = _mm256_add_epi32(
        _mm256_slli_epi32(
            ByteDot(kept, _mm256_setr_epi8(0, 0, 0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 5, 6, 7, 8, 9, 10,
                                           11, 12, 13, 15, 16, 18, 19, 21, 22, 24, 26, 28, 30)),
            5),
        ByteDot(kept, _mm256_setr_epi8(0, 1, 4, 9, 16, 25, 4, 17, 0, 17, 4, 25, 16, 9, 4, 1, 0, 1,
                                       4, 9, 16, 25, 4, 17, 0, 17, 4, 25, 16, 9, 4, 1)));
    // Per 128-bit half {S0, S1, S2, S2} after two rounds of pairwise adds; then the halves.
    const __m256i halves = _mm256_hadd_epi32(_mm256_hadd_epi32(s0, s1), _mm256_hadd_epi32(s2, s2));
    AddBlockSums(_mm_add_epi32(_mm256_castsi256_si128(halves), _mm256_extracti128_si256(halves, 1)),
                 x, moments);
    // The largest weight: the smallest of 0xFFFF - w over the 16-bit maxima.
    __m128i peak = _mm_max_epu8(_mm256_castsi256_si128(kept), _mm256_extracti128_si256(kept, 1));
    peak = _mm_cvtepu8_epi16(_mm_max_epu8(peak, _mm_srli_si128(peak, 8)));
    const __m128i smallest = _mm_minpos_epu16(_mm_xor_si128(peak, _mm_set1_epi16(-1)));
    const int peak_w = 0xFFFF - (_mm_cvtsi128_si32(smallest) & 0xFFFF);
    moments->peak = PeakOf(moments->peak, threshold, peak_w);
  }
};

// Bytes [first, last) of bytes skip .. skip + 31 of a lane mask.
__attribute__((target("avx2"))) inline __m256i KeepBytes256(int first, int last, int skip) {
  return _mm256_andnot_si256(
      _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLaneMask + 64 - first + skip)),
      _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLaneMask + 64 - last + skip)));
}

// Sums of 16-bit weights (all 16 bits used) times factors, in 32-bit lanes: the weights'
// bytes are multiplied apart and recombined, w = 256 high + low.
__attribute__((target("avx2"))) inline __m256i WordDot(__m256i lo, __m256i hi, __m256i factor_lo,
                                                       __m256i factor_hi) {
  const __m256i low_byte = _mm256_set1_epi16(0xFF);
  const __m256i low =
      _mm256_add_epi32(_mm256_madd_epi16(_mm256_and_si256(lo, low_byte), factor_lo),
                       _mm256_madd_epi16(_mm256_and_si256(hi, low_byte), factor_hi));
  const __m256i high = _mm256_add_epi32(_mm256_madd_epi16(_mm256_srli_epi16(lo, 8), factor_lo),
                                        _mm256_madd_epi16(_mm256_srli_epi16(hi, 8), factor_hi));
  return _mm256_add_epi32(low, _mm256_slli_epi32(high, 8));
}

// 32 Mono16 pixels in two vectors of 16 words, weights split into bytes as in the SSE2 piece
// (largest total 65535 x 10416 < 2^31).
struct Mono16Avx2Piece {
  __m256i w_lo;  // Pixels 0..15.
  __m256i w_hi;  // Pixels 16..31.
  int x;
  int threshold;
  __attribute__((target("avx2"))) void operator()(int first, int last, RunMoments* moments) const {
    const __m256i lo = _mm256_and_si256(w_lo, KeepBytes256(2 * first, 2 * last, 0));
    const __m256i hi = _mm256_and_si256(w_hi, KeepBytes256(2 * first, 2 * last, 32));
    const __m256i ones = _mm256_set1_epi16(1);
    const __m256i s0 = WordDot(lo, hi, ones, ones);
    const __m256i s1 =
        WordDot(lo, hi, _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15),
                _mm256_setr_epi16(16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31));
    const __m256i s2 = WordDot(
        lo, hi, _mm256_setr_epi16(0, 1, 4, 9, 16, 25, 36, 49, 64, 81, 100, 121, 144, 169, 196, 225),
        _mm256_setr_epi16(256, 289, 324, 361, 400, 441, 484, 529, 576, 625, 676, 729, 784, 841, 900,
                          961));
    const __m256i halves = _mm256_hadd_epi32(_mm256_hadd_epi32(s0, s1), _mm256_hadd_epi32(s2, s2));
    AddBlockSums(_mm_add_epi32(_mm256_castsi256_si128(halves), _mm256_extracti128_si256(halves, 1)),
                 x, moments);
    const __m256i peak_words = _mm256_max_epu16(lo, hi);
    const __m128i peak =
        _mm_max_epu16(_mm256_castsi256_si128(peak_words), _mm256_extracti128_si256(peak_words, 1));
    const __m128i smallest = _mm_minpos_epu16(_mm_xor_si128(peak, _mm_set1_epi16(-1)));
    const int peak_w = 0xFFFF - (_mm_cvtsi128_si32(smallest) & 0xFFFF);
    moments->peak = PeakOf(moments->peak, threshold, peak_w);
  }
};

// One block of 16 Mono8 pixels of the SSE2 scan; `level` is the threshold in every byte and
// `limit` the threshold with its top bit flipped: SSE2 has only signed byte / word compares,
// and flipping the top bit maps unsigned order onto signed order, so (v ^ 0x80) > (t ^ 0x80)
// as signed is v > t as unsigned. Thresholds outside the pixel range never reach the compares
// (see TileCursor and the tiled scans).
inline void WalkMono8Sse2(__m128i pixels, int x, __m128i limit, __m128i level, int threshold,
                          PixelRun* runs, RunMoments* moments, ScanState* state) {
  const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
  const __m128i bright = _mm_cmpgt_epi8(_mm_xor_si128(pixels, bias), limit);
  const uint32_t mask = static_cast<uint32_t>(_mm_movemask_epi8(bright));
  if (mask == 0 && !state->in_run) return;
  WalkBlock<16>(mask, x, runs, moments, state,
                Mono8Sse2Piece{_mm_subs_epu8(pixels, level), x, threshold});
}

// The scan of a row cut into tiles whose width is a multiple of 128 pixels, so that every
// block of the skip loop lies in one tile: the block's threshold is looked up as the loop
// goes, with no per-tile set-up. A threshold outside 0..255 sends its block to ScanScalar.
inline int ScanRowTiledMono8Sse2(const uint8_t* row, int x0, int x1, RowThresholds thresholds,
                                 PixelRun* runs, RunMoments* moments) {
  const __m128i zero = _mm_setzero_si128();
  ScanState state;
  const int* tile_level = thresholds.levels;
  int64_t tile_end = x0 + static_cast<int64_t>(thresholds.tile_width);
  int x = x0;
  for (; x + 64 <= x1; x += 64) {
    if (x >= tile_end) {
      ++tile_level;
      tile_end += thresholds.tile_width;
    }
    const int threshold = *tile_level;
    if (threshold < 0 || threshold > kMono8Max) {
      ScanScalar<Mono8At>(row, x, x + 64, threshold, runs, moments, &state);
      continue;
    }
    const __m128i level = _mm_set1_epi8(static_cast<char>(threshold));
    const auto* p = reinterpret_cast<const __m128i*>(row + x);
    if (!state.in_run) {
      const __m128i peak =
          _mm_max_epu8(_mm_max_epu8(_mm_loadu_si128(p), _mm_loadu_si128(p + 1)),
                       _mm_max_epu8(_mm_loadu_si128(p + 2), _mm_loadu_si128(p + 3)));
      if (_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(peak, level), zero)) == 0xFFFF) continue;
    }
    const __m128i limit = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
    for (int k = 0; k < 4; ++k) {
      WalkMono8Sse2(_mm_loadu_si128(p + k), x + 16 * k, limit, level, threshold, runs, moments,
                    &state);
    }
  }
  if (x < x1) {  // Under 64 pixels, all in one tile.
    if (x >= tile_end) ++tile_level;
    const int threshold = *tile_level;
    if (threshold >= 0 && threshold <= kMono8Max) {
      const __m128i level = _mm_set1_epi8(static_cast<char>(threshold));
      const __m128i limit = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
      for (; x + 16 <= x1; x += 16) {
        WalkMono8Sse2(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x)), x, limit, level,
                      threshold, runs, moments, &state);
      }
    }
    ScanScalar<Mono8At>(row, x, x1, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

inline int ScanRowMono8Sse2(const uint8_t* row, int x0, int x1, RowThresholds thresholds,
                            PixelRun* runs, RunMoments* moments) {
  if (thresholds.tile_width < x1 - x0 && thresholds.tile_width % 128 == 0) {
    return ScanRowTiledMono8Sse2(row, x0, x1, thresholds, runs, moments);
  }
  const __m128i zero = _mm_setzero_si128();
  ScanState state;
  TileCursor<kMono8Max> tiles(x0, x1, thresholds);
  int x = 0, end = 0, threshold = 0;
  while (tiles.Next(runs, moments, &state, &x, &end, &threshold)) {
    if (threshold < 0) {
      ScanScalar<Mono8At>(row, x, end, threshold, runs, moments, &state);
      continue;
    }
    const __m128i limit = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
    const __m128i level = _mm_set1_epi8(static_cast<char>(threshold));
    const auto walk = [&](__m128i pixels, int at) {
      WalkMono8Sse2(pixels, at, limit, level, threshold, runs, moments, &state);
    };
    // Outside a run, 64 dark pixels are skipped at the cost of three byte maxima and one
    // saturating subtraction: max - threshold is zero exactly when no pixel is above it.
    while (x + 64 <= end) {
      const auto* p = reinterpret_cast<const __m128i*>(row + x);
      if (!state.in_run) {
        const __m128i peak =
            _mm_max_epu8(_mm_max_epu8(_mm_loadu_si128(p), _mm_loadu_si128(p + 1)),
                         _mm_max_epu8(_mm_loadu_si128(p + 2), _mm_loadu_si128(p + 3)));
        if (_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(peak, level), zero)) == 0xFFFF) {
          x += 64;
          continue;
        }
      }
      for (int k = 0; k < 4; ++k) walk(_mm_loadu_si128(p + k), x + 16 * k);
      x += 64;
    }
    for (; x + 16 <= end; x += 16) {
      walk(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x)), x);
    }
    ScanScalar<Mono8At>(row, x, end, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

inline int ScanRowMono16Sse2(const uint8_t* row, int x0, int x1, RowThresholds thresholds,
                             PixelRun* runs, RunMoments* moments) {
  const __m128i bias = _mm_set1_epi16(static_cast<short>(0x8000));
  ScanState state;
  TileCursor<kMono16Max> tiles(x0, x1, thresholds);
  int x = 0, end = 0, threshold = 0;
  while (tiles.Next(runs, moments, &state, &x, &end, &threshold)) {
    if (threshold < 0) {
      ScanScalar<Mono16At>(row, x, end, threshold, runs, moments, &state);
      continue;
    }
    const __m128i limit = _mm_set1_epi16(static_cast<short>(threshold ^ 0x8000));
    const __m128i level = _mm_set1_epi16(static_cast<short>(threshold));
    for (; x + 16 <= end; x += 16) {
      // x86 is little-endian, so the words load as the pixel values. Two compares of 8 words
      // pack into one byte mask of 16 pixels.
      const uint8_t* p = row + 2 * x;
      const __m128i lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
      const __m128i hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16));
      const __m128i bright_lo = _mm_cmpgt_epi16(_mm_xor_si128(lo, bias), limit);
      const __m128i bright_hi = _mm_cmpgt_epi16(_mm_xor_si128(hi, bias), limit);
      const uint32_t mask =
          static_cast<uint32_t>(_mm_movemask_epi8(_mm_packs_epi16(bright_lo, bright_hi)));
      if (mask == 0 && !state.in_run) continue;
      WalkBlock<16>(
          mask, x, runs, moments, &state,
          Mono16Sse2Piece{_mm_subs_epu16(lo, level), _mm_subs_epu16(hi, level), x, threshold});
    }
    ScanScalar<Mono16At>(row, x, end, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

// One block of 32 Mono8 pixels of the AVX2 scan; `limit` and `level` as in WalkMono8Sse2.
__attribute__((target("avx2"))) inline void WalkMono8Avx2(__m256i pixels, int x, __m256i limit,
                                                          __m256i level, int threshold,
                                                          PixelRun* runs, RunMoments* moments,
                                                          ScanState* state) {
  const __m256i bias = _mm256_set1_epi8(static_cast<char>(0x80));
  const __m256i bright = _mm256_cmpgt_epi8(_mm256_xor_si256(pixels, bias), limit);
  const uint32_t mask = static_cast<uint32_t>(_mm256_movemask_epi8(bright));
  if (mask == 0 && !state->in_run) return;
  WalkBlock<32>(mask, x, runs, moments, state,
                Mono8Avx2Piece{_mm256_subs_epu8(pixels, level), x, threshold});
}

// One threshold in 0..255 for the whole row, the common case: the skip loop alone, with no
// tile bookkeeping at all.
__attribute__((target("avx2"))) inline int ScanRowSingleMono8Avx2(const uint8_t* row, int x0,
                                                                  int x1, int threshold,
                                                                  PixelRun* runs,
                                                                  RunMoments* moments) {
  ScanState state;
  const __m256i level = _mm256_set1_epi8(static_cast<char>(threshold));
  const __m256i limit = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
  int x = x0;
  // As in the SSE2 scan, but 128 dark pixels at a time.
  while (x + 128 <= x1) {
    const auto* p = reinterpret_cast<const __m256i*>(row + x);
    if (!state.in_run) {
      const __m256i peak =
          _mm256_max_epu8(_mm256_max_epu8(_mm256_loadu_si256(p), _mm256_loadu_si256(p + 1)),
                          _mm256_max_epu8(_mm256_loadu_si256(p + 2), _mm256_loadu_si256(p + 3)));
      const __m256i excess = _mm256_subs_epu8(peak, level);
      if (_mm256_testz_si256(excess, excess)) {
        x += 128;
        continue;
      }
    }
    for (int k = 0; k < 4; ++k) {
      WalkMono8Avx2(_mm256_loadu_si256(p + k), x + 32 * k, limit, level, threshold, runs, moments,
                    &state);
    }
    x += 128;
  }
  for (; x + 32 <= x1; x += 32) {
    WalkMono8Avx2(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + x)), x, limit, level,
                  threshold, runs, moments, &state);
  }
  ScanScalar<Mono8At>(row, x, x1, threshold, runs, moments, &state);
  return Finish(x1, runs, moments, &state);
}

// As ScanRowTiledMono8Sse2, 128 pixels at a time.
__attribute__((target("avx2"))) inline int ScanRowTiledMono8Avx2(const uint8_t* row, int x0, int x1,
                                                                 RowThresholds thresholds,
                                                                 PixelRun* runs,
                                                                 RunMoments* moments) {
  ScanState state;
  const int* tile_level = thresholds.levels;
  int64_t tile_end = x0 + static_cast<int64_t>(thresholds.tile_width);
  int x = x0;
  for (; x + 128 <= x1; x += 128) {
    if (x >= tile_end) {
      ++tile_level;
      tile_end += thresholds.tile_width;
    }
    const int threshold = *tile_level;
    if (threshold < 0 || threshold > kMono8Max) {
      ScanScalar<Mono8At>(row, x, x + 128, threshold, runs, moments, &state);
      continue;
    }
    const __m256i level = _mm256_set1_epi8(static_cast<char>(threshold));
    const auto* p = reinterpret_cast<const __m256i*>(row + x);
    if (!state.in_run) {
      const __m256i peak =
          _mm256_max_epu8(_mm256_max_epu8(_mm256_loadu_si256(p), _mm256_loadu_si256(p + 1)),
                          _mm256_max_epu8(_mm256_loadu_si256(p + 2), _mm256_loadu_si256(p + 3)));
      const __m256i excess = _mm256_subs_epu8(peak, level);
      if (_mm256_testz_si256(excess, excess)) continue;
    }
    const __m256i limit = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
    for (int k = 0; k < 4; ++k) {
      WalkMono8Avx2(_mm256_loadu_si256(p + k), x + 32 * k, limit, level, threshold, runs, moments,
                    &state);
    }
  }
  if (x < x1) {  // Under 128 pixels, all in one tile.
    if (x >= tile_end) ++tile_level;
    const int threshold = *tile_level;
    if (threshold >= 0 && threshold <= kMono8Max) {
      const __m256i level = _mm256_set1_epi8(static_cast<char>(threshold));
      const __m256i limit = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
      for (; x + 32 <= x1; x += 32) {
        WalkMono8Avx2(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + x)), x, limit,
                      level, threshold, runs, moments, &state);
      }
    }
    ScanScalar<Mono8At>(row, x, x1, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

__attribute__((target("avx2"))) inline int ScanRowMono8Avx2(const uint8_t* row, int x0, int x1,
                                                            RowThresholds thresholds,
                                                            PixelRun* runs, RunMoments* moments) {
  if (thresholds.tile_width >= x1 - x0 && thresholds.levels[0] >= 0 &&
      thresholds.levels[0] <= kMono8Max) {
    return ScanRowSingleMono8Avx2(row, x0, x1, thresholds.levels[0], runs, moments);
  }
  if (thresholds.tile_width % 128 == 0) {
    return ScanRowTiledMono8Avx2(row, x0, x1, thresholds, runs, moments);
  }
  ScanState state;
  TileCursor<kMono8Max> tiles(x0, x1, thresholds);
  int x = 0, end = 0, threshold = 0;
  while (tiles.Next(runs, moments, &state, &x, &end, &threshold)) {
    if (threshold < 0) {
      ScanScalar<Mono8At>(row, x, end, threshold, runs, moments, &state);
      continue;
    }
    const __m256i limit = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
    const __m256i level = _mm256_set1_epi8(static_cast<char>(threshold));
    // As in the SSE2 scan, but 128 dark pixels at a time.
    while (x + 128 <= end) {
      const auto* p = reinterpret_cast<const __m256i*>(row + x);
      if (!state.in_run) {
        const __m256i peak =
            _mm256_max_epu8(_mm256_max_epu8(_mm256_loadu_si256(p), _mm256_loadu_si256(p + 1)),
                            _mm256_max_epu8(_mm256_loadu_si256(p + 2), _mm256_loadu_si256(p + 3)));
        const __m256i excess = _mm256_subs_epu8(peak, level);
        if (_mm256_testz_si256(excess, excess)) {
          x += 128;
          continue;
        }
      }
      for (int k = 0; k < 4; ++k) {
        WalkMono8Avx2(_mm256_loadu_si256(p + k), x + 32 * k, limit, level, threshold, runs, moments,
                      &state);
      }
      x += 128;
    }
    for (; x + 32 <= end; x += 32) {
      WalkMono8Avx2(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + x)), x, limit, level,
                    threshold, runs, moments, &state);
    }
    ScanScalar<Mono8At>(row, x, end, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

__attribute__((target("avx2"))) inline int ScanRowMono16Avx2(const uint8_t* row, int x0, int x1,
                                                             RowThresholds thresholds,
                                                             PixelRun* runs, RunMoments* moments) {
  const __m256i bias = _mm256_set1_epi16(static_cast<short>(0x8000));
  ScanState state;
  TileCursor<kMono16Max> tiles(x0, x1, thresholds);
  int x = 0, end = 0, threshold = 0;
  while (tiles.Next(runs, moments, &state, &x, &end, &threshold)) {
    if (threshold < 0) {
      ScanScalar<Mono16At>(row, x, end, threshold, runs, moments, &state);
      continue;
    }
    const __m256i limit = _mm256_set1_epi16(static_cast<short>(threshold ^ 0x8000));
    const __m256i level = _mm256_set1_epi16(static_cast<short>(threshold));
    for (; x + 32 <= end; x += 32) {
      const uint8_t* p = row + 2 * x;
      const __m256i lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
      const __m256i hi = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32));
      const __m256i bright_lo = _mm256_cmpgt_epi16(_mm256_xor_si256(lo, bias), limit);
      const __m256i bright_hi = _mm256_cmpgt_epi16(_mm256_xor_si256(hi, bias), limit);
      // The pack works per 128-bit lane (lo0-7, hi0-7, lo8-15, hi8-15); the permute restores
      // pixel order before the byte mask is taken.
      const __m256i packed =
          _mm256_permute4x64_epi64(_mm256_packs_epi16(bright_lo, bright_hi), 0xD8);
      const uint32_t mask = static_cast<uint32_t>(_mm256_movemask_epi8(packed));
      if (mask == 0 && !state.in_run) continue;
      WalkBlock<32>(mask, x, runs, moments, &state,
                    Mono16Avx2Piece{_mm256_subs_epu16(lo, level), _mm256_subs_epu16(hi, level), x,
                                    threshold});
    }
    ScanScalar<Mono16At>(row, x, end, threshold, runs, moments, &state);
  }
  return Finish(x1, runs, moments, &state);
}

#endif  // MOCAP_DETECTOR_SCAN_X86

// The rows of a region, one row scanner call each, with the thresholds of each row of tiles.
// One call scans many rows, so the per-row cost is a loop iteration rather than a call.
template <int (*kScanRow)(const uint8_t*, int, int, RowThresholds, PixelRun*, RunMoments*)>
inline int ScanRows(const ScanRegion& region, int y, int capacity, PixelRun* runs,
                    RunMoments* moments, int* row_counts) {
  const int per_row = (region.x1 - region.x0 + 1) / 2;
  const int64_t tile_height = std::max(1, region.tile_height);
  int tile_row = static_cast<int>((y - region.y0) / tile_height);
  int64_t tile_row_end = region.y0 + (tile_row + 1) * tile_height;
  int used = 0, rows = 0;
  for (; y < region.y1 && capacity - used >= per_row; ++y) {
    if (y >= tile_row_end) {
      ++tile_row;
      tile_row_end += tile_height;
    }
    const RowThresholds thresholds{
        region.levels + static_cast<std::ptrdiff_t>(tile_row) * region.tiles_x, region.tile_width};
    const int count = kScanRow(region.data + static_cast<std::ptrdiff_t>(y) * region.stride_bytes,
                               region.x0, region.x1, thresholds, runs + used, moments + used);
    row_counts[rows++] = count;
    used += count;
  }
  return rows;
}

// Every path's region scanner is flattened: the row scanner, the generic walk and the SIMD
// pieces all inline into it.
__attribute__((flatten)) int ScanRowsMono8Scalar(const ScanRegion& region, int y, int capacity,
                                                 PixelRun* runs, RunMoments* moments,
                                                 int* row_counts) {
  return ScanRows<&ScanRowScalar<Mono8At, kMono8Max>>(region, y, capacity, runs, moments,
                                                      row_counts);
}
__attribute__((flatten)) int ScanRowsMono16Scalar(const ScanRegion& region, int y, int capacity,
                                                  PixelRun* runs, RunMoments* moments,
                                                  int* row_counts) {
  return ScanRows<&ScanRowScalar<Mono16At, kMono16Max>>(region, y, capacity, runs, moments,
                                                        row_counts);
}
#if MOCAP_DETECTOR_SCAN_X86
__attribute__((flatten)) int ScanRowsMono8Sse2(const ScanRegion& region, int y, int capacity,
                                               PixelRun* runs, RunMoments* moments,
                                               int* row_counts) {
  return ScanRows<&ScanRowMono8Sse2>(region, y, capacity, runs, moments, row_counts);
}
__attribute__((flatten)) int ScanRowsMono16Sse2(const ScanRegion& region, int y, int capacity,
                                                PixelRun* runs, RunMoments* moments,
                                                int* row_counts) {
  return ScanRows<&ScanRowMono16Sse2>(region, y, capacity, runs, moments, row_counts);
}
__attribute__((target("avx2"), flatten)) int ScanRowsMono8Avx2(const ScanRegion& region, int y,
                                                               int capacity, PixelRun* runs,
                                                               RunMoments* moments,
                                                               int* row_counts) {
  return ScanRows<&ScanRowMono8Avx2>(region, y, capacity, runs, moments, row_counts);
}
__attribute__((target("avx2"), flatten)) int ScanRowsMono16Avx2(const ScanRegion& region, int y,
                                                                int capacity, PixelRun* runs,
                                                                RunMoments* moments,
                                                                int* row_counts) {
  return ScanRows<&ScanRowMono16Avx2>(region, y, capacity, runs, moments, row_counts);
}
#endif  // MOCAP_DETECTOR_SCAN_X86

}  // namespace

bool PathSupported(ScanPath path) {
  switch (path) {
    case ScanPath::kAuto:
    case ScanPath::kScalar:
      return true;
#if MOCAP_DETECTOR_SCAN_X86
    case ScanPath::kSse2:
#if defined(__x86_64__)
      return true;  // Part of x86-64 itself.
#else
      return __builtin_cpu_supports("sse2");
#endif
    case ScanPath::kAvx2:
      return __builtin_cpu_supports("avx2");
#else
    case ScanPath::kSse2:
    case ScanPath::kAvx2:
      return false;
#endif
  }
  return false;
}

ScanPath BestSupportedPath() {
  static const ScanPath best = [] {
    if (PathSupported(ScanPath::kAvx2)) return ScanPath::kAvx2;
    if (PathSupported(ScanPath::kSse2)) return ScanPath::kSse2;
    return ScanPath::kScalar;
  }();
  return best;
}

ScanPath ResolvePath(ScanPath requested) {
  switch (requested) {
    case ScanPath::kAuto:
      return BestSupportedPath();
    case ScanPath::kAvx2:
      if (PathSupported(ScanPath::kAvx2)) return ScanPath::kAvx2;
      [[fallthrough]];
    case ScanPath::kSse2:
      if (PathSupported(ScanPath::kSse2)) return ScanPath::kSse2;
      [[fallthrough]];
    case ScanPath::kScalar:
      return ScanPath::kScalar;
  }
  return ScanPath::kScalar;
}

ScanRowsFn Mono8Scanner(ScanPath path) {
  switch (ResolvePath(path)) {
#if MOCAP_DETECTOR_SCAN_X86
    case ScanPath::kAvx2:
      return &ScanRowsMono8Avx2;
    case ScanPath::kSse2:
      return &ScanRowsMono8Sse2;
#endif
    default:
      return &ScanRowsMono8Scalar;
  }
}

ScanRowsFn Mono16Scanner(ScanPath path) {
  switch (ResolvePath(path)) {
#if MOCAP_DETECTOR_SCAN_X86
    case ScanPath::kAvx2:
      return &ScanRowsMono16Avx2;
    case ScanPath::kSse2:
      return &ScanRowsMono16Sse2;
#endif
    default:
      return &ScanRowsMono16Scalar;
  }
}

}  // namespace detector_scan
}  // namespace mocap::acquisition
