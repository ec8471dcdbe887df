// SPDX-License-Identifier: Apache-2.0
// Row scanners of the marker detector: scalar, SSE2 and AVX2 run-length encoding of bright pixels.
#include "acquisition/detector_scan.h"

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

inline int Mono8At(const uint8_t* row, int x) { return row[x]; }
inline int Mono16At(const uint8_t* row, int x) {
  return static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8);
}

// State of a row scan carried from block to block: whether the last pixel seen was bright and,
// if so, where its run began.
struct ScanState {
  bool in_run = false;
  int run_begin = 0;
  int count = 0;
};

// Pixel-by-pixel scan of [x, x1): the scalar path, and the tail of the SIMD ones.
template <int (*kRead)(const uint8_t*, int)>
inline void ScanScalar(const uint8_t* row, int x, int x1, int threshold, PixelRun* runs,
                       ScanState* state) {
  for (; x < x1; ++x) {
    const bool bright = kRead(row, x) > threshold;
    if (bright == state->in_run) continue;
    if (bright) {
      state->run_begin = x;
    } else {
      runs[state->count++] = PixelRun{state->run_begin, x};
    }
    state->in_run = bright;
  }
}

inline int Finish(int x1, PixelRun* runs, ScanState* state) {
  if (state->in_run) runs[state->count++] = PixelRun{state->run_begin, x1};
  return state->count;
}

// Turns the bright mask of one block of pixels (bit i = pixel x + i) into run boundaries. A
// boundary lies where a pixel differs from its left neighbour, so the set bits of
// mask ^ (mask << 1 | in_run) are the boundaries, alternately run starts and run ends.
// All-dark blocks outside a run and all-bright blocks inside one have no boundary at all.
inline void WalkMask(uint32_t mask, uint64_t block_bits, int x, PixelRun* runs, ScanState* state) {
  uint64_t boundaries =
      (mask ^ ((static_cast<uint64_t>(mask) << 1) | (state->in_run ? 1u : 0u))) & block_bits;
  while (boundaries != 0) {
    const int offset = __builtin_ctzll(boundaries);
    if (state->in_run) {
      runs[state->count++] = PixelRun{state->run_begin, x + offset};
    } else {
      state->run_begin = x + offset;
    }
    state->in_run = !state->in_run;
    boundaries &= boundaries - 1;
  }
}

int ScanMono8Scalar(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs) {
  ScanState state;
  ScanScalar<Mono8At>(row, x0, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

int ScanMono16Scalar(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs) {
  ScanState state;
  ScanScalar<Mono16At>(row, x0, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

#if MOCAP_DETECTOR_SCAN_X86

// SSE2 has only signed byte / word compares: flipping the top bit maps unsigned order onto
// signed order, so (v ^ 0x80) > (t ^ 0x80) as signed is v > t as unsigned. Thresholds outside
// the pixel range never reach here (see the wrappers below).
int ScanMono8Sse2(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs) {
  const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
  const __m128i limit = _mm_set1_epi8(static_cast<char>(threshold ^ 0x80));
  const __m128i level = _mm_set1_epi8(static_cast<char>(threshold));
  const __m128i zero = _mm_setzero_si128();
  ScanState state;
  int x = x0;
  // Outside a run, 64 dark pixels are skipped at the cost of three byte maxima and one
  // saturating subtraction: max - threshold is zero exactly when no pixel is above it.
  while (x + 64 <= x1) {
    if (!state.in_run) {
      const auto* p = reinterpret_cast<const __m128i*>(row + x);
      const __m128i peak =
          _mm_max_epu8(_mm_max_epu8(_mm_loadu_si128(p), _mm_loadu_si128(p + 1)),
                       _mm_max_epu8(_mm_loadu_si128(p + 2), _mm_loadu_si128(p + 3)));
      if (_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(peak, level), zero)) == 0xFFFF) {
        x += 64;
        continue;
      }
    }
    for (const int end = x + 64; x < end; x += 16) {
      const __m128i pixels = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
      const __m128i bright = _mm_cmpgt_epi8(_mm_xor_si128(pixels, bias), limit);
      WalkMask(static_cast<uint32_t>(_mm_movemask_epi8(bright)), 0xFFFFu, x, runs, &state);
    }
  }
  for (; x + 16 <= x1; x += 16) {
    const __m128i pixels = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
    const __m128i bright = _mm_cmpgt_epi8(_mm_xor_si128(pixels, bias), limit);
    const uint32_t mask = static_cast<uint32_t>(_mm_movemask_epi8(bright));
    if ((mask == 0 && !state.in_run) || (mask == 0xFFFFu && state.in_run)) continue;
    WalkMask(mask, 0xFFFFu, x, runs, &state);
  }
  ScanScalar<Mono8At>(row, x, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

int ScanMono16Sse2(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs) {
  const __m128i bias = _mm_set1_epi16(static_cast<short>(0x8000));
  const __m128i limit = _mm_set1_epi16(static_cast<short>(threshold ^ 0x8000));
  ScanState state;
  int x = x0;
  for (; x + 16 <= x1; x += 16) {
    // x86 is little-endian, so the words load as the pixel values. Two compares of 8 words
    // pack into one byte mask of 16 pixels.
    const uint8_t* p = row + 2 * x;
    const __m128i lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const __m128i hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16));
    const __m128i bright_lo = _mm_cmpgt_epi16(_mm_xor_si128(lo, bias), limit);
    const __m128i bright_hi = _mm_cmpgt_epi16(_mm_xor_si128(hi, bias), limit);
    const uint32_t mask =
        static_cast<uint32_t>(_mm_movemask_epi8(_mm_packs_epi16(bright_lo, bright_hi)));
    if ((mask == 0 && !state.in_run) || (mask == 0xFFFFu && state.in_run)) continue;
    WalkMask(mask, 0xFFFFu, x, runs, &state);
  }
  ScanScalar<Mono16At>(row, x, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

__attribute__((target("avx2"))) int ScanMono8Avx2(const uint8_t* row, int x0, int x1, int threshold,
                                                  PixelRun* runs) {
  const __m256i bias = _mm256_set1_epi8(static_cast<char>(0x80));
  const __m256i limit = _mm256_set1_epi8(static_cast<char>(threshold ^ 0x80));
  const __m256i level = _mm256_set1_epi8(static_cast<char>(threshold));
  ScanState state;
  int x = x0;
  // As in the SSE2 scan, but 128 dark pixels at a time.
  while (x + 128 <= x1) {
    if (!state.in_run) {
      const auto* p = reinterpret_cast<const __m256i*>(row + x);
      const __m256i peak =
          _mm256_max_epu8(_mm256_max_epu8(_mm256_loadu_si256(p), _mm256_loadu_si256(p + 1)),
                          _mm256_max_epu8(_mm256_loadu_si256(p + 2), _mm256_loadu_si256(p + 3)));
      const __m256i excess = _mm256_subs_epu8(peak, level);
      if (_mm256_testz_si256(excess, excess)) {
        x += 128;
        continue;
      }
    }
    for (const int end = x + 128; x < end; x += 32) {
      const __m256i pixels = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + x));
      const __m256i bright = _mm256_cmpgt_epi8(_mm256_xor_si256(pixels, bias), limit);
      WalkMask(static_cast<uint32_t>(_mm256_movemask_epi8(bright)), 0xFFFFFFFFu, x, runs, &state);
    }
  }
  for (; x + 32 <= x1; x += 32) {
    const __m256i pixels = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + x));
    const __m256i bright = _mm256_cmpgt_epi8(_mm256_xor_si256(pixels, bias), limit);
    const uint32_t mask = static_cast<uint32_t>(_mm256_movemask_epi8(bright));
    if ((mask == 0 && !state.in_run) || (mask == 0xFFFFFFFFu && state.in_run)) continue;
    WalkMask(mask, 0xFFFFFFFFu, x, runs, &state);
  }
  ScanScalar<Mono8At>(row, x, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

__attribute__((target("avx2"))) int ScanMono16Avx2(const uint8_t* row, int x0, int x1,
                                                   int threshold, PixelRun* runs) {
  const __m256i bias = _mm256_set1_epi16(static_cast<short>(0x8000));
  const __m256i limit = _mm256_set1_epi16(static_cast<short>(threshold ^ 0x8000));
  ScanState state;
  int x = x0;
  for (; x + 32 <= x1; x += 32) {
    const uint8_t* p = row + 2 * x;
    const __m256i lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    const __m256i hi = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32));
    const __m256i bright_lo = _mm256_cmpgt_epi16(_mm256_xor_si256(lo, bias), limit);
    const __m256i bright_hi = _mm256_cmpgt_epi16(_mm256_xor_si256(hi, bias), limit);
    // The pack works per 128-bit lane (lo0-7, hi0-7, lo8-15, hi8-15); the permute restores
    // pixel order before the byte mask is taken.
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packs_epi16(bright_lo, bright_hi), 0xD8);
    const uint32_t mask = static_cast<uint32_t>(_mm256_movemask_epi8(packed));
    if ((mask == 0 && !state.in_run) || (mask == 0xFFFFFFFFu && state.in_run)) continue;
    WalkMask(mask, 0xFFFFFFFFu, x, runs, &state);
  }
  ScanScalar<Mono16At>(row, x, x1, threshold, runs, &state);
  return Finish(x1, runs, &state);
}

#endif  // MOCAP_DETECTOR_SCAN_X86

// Thresholds outside the pixel range make every pixel bright or none; the SIMD compares would
// wrap, so such rows are answered here, the same way for every path.
template <ScanRowFn kScan, int kMaxLevel>
int ScanChecked(const uint8_t* row, int x0, int x1, int threshold, PixelRun* runs) {
  if (x0 >= x1 || threshold >= kMaxLevel) return 0;
  if (threshold < 0) {
    runs[0] = PixelRun{x0, x1};
    return 1;
  }
  return kScan(row, x0, x1, threshold, runs);
}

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

ScanRowFn Mono8Scanner(ScanPath path) {
  switch (ResolvePath(path)) {
#if MOCAP_DETECTOR_SCAN_X86
    case ScanPath::kAvx2:
      return &ScanChecked<&ScanMono8Avx2, 255>;
    case ScanPath::kSse2:
      return &ScanChecked<&ScanMono8Sse2, 255>;
#endif
    default:
      return &ScanChecked<&ScanMono8Scalar, 255>;
  }
}

ScanRowFn Mono16Scanner(ScanPath path) {
  switch (ResolvePath(path)) {
#if MOCAP_DETECTOR_SCAN_X86
    case ScanPath::kAvx2:
      return &ScanChecked<&ScanMono16Avx2, 65535>;
    case ScanPath::kSse2:
      return &ScanChecked<&ScanMono16Sse2, 65535>;
#endif
    default:
      return &ScanChecked<&ScanMono16Scalar, 65535>;
  }
}

}  // namespace detector_scan
}  // namespace mocap::acquisition
