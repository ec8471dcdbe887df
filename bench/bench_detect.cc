// SPDX-License-Identifier: Apache-2.0
// Detection speed: our SIMD run-length detector against OpenCV baselines and one memory pass.
//
// Every benchmark works on the same 2048 x 1088 Mono8 frame rendered by firmware_sim (sensor
// noise on, default RenderOptions) with 50 or 200 markers, the benchmark argument, so the
// ratios of one run compare like with like. MemoryPass reads every byte once (a vectorised
// sum): the floor no detector can beat.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "acquisition/marker_detector.h"
#include "core/camera.h"
#include "core/rigid3d.h"
#include "core/types.h"
#include "firmware_sim/renderer.h"

namespace {

using mocap::acquisition::DetectorOptions;
using mocap::acquisition::MarkerDetector;
using mocap::acquisition::ScanPath;

constexpr int kWidth = 2048;
constexpr int kHeight = 1088;
constexpr int kThreshold = DetectorOptions{}.threshold;

struct BenchFrame {
  std::vector<uint8_t> pixels;
  int visible_markers = 0;

  mocap::ImageView View() const {
    return mocap::ImageView{pixels.data(), kWidth, kHeight, kWidth, mocap::PixelFormat::kMono8};
  }
  cv::Mat Mat() const {
    return cv::Mat(kHeight, kWidth, CV_8UC1, const_cast<uint8_t*>(pixels.data()),
                   static_cast<size_t>(kWidth));
  }
};

// A camera at the world origin looking along +Z (identity cam_from_world) with a 2 MP sensor.
mocap::CameraModel BenchCamera() {
  mocap::Intrinsics intrinsics;
  intrinsics.width = kWidth;
  intrinsics.height = kHeight;
  intrinsics.fx = intrinsics.fy = 1400.0;
  intrinsics.cx = (kWidth - 1) / 2.0;
  intrinsics.cy = (kHeight - 1) / 2.0;
  return mocap::CameraModel("bench", intrinsics, mocap::Rigid3d());
}

// Markers at random visible pixels at least 24 px apart, at depths over a studio volume
// (3 to 6.5 m), rendered by firmware_sim's renderer. Cached: rendered once per marker count.
const BenchFrame& FrameWithMarkers(int num_markers) {
  static std::map<int, std::unique_ptr<BenchFrame>> frames;
  auto& slot = frames[num_markers];
  if (slot) return *slot;
  const mocap::CameraModel camera = BenchCamera();
  std::mt19937 rng(static_cast<uint32_t>(1000 + num_markers));
  std::uniform_real_distribution<double> u_px(30.0, kWidth - 31.0), v_px(30.0, kHeight - 31.0),
      depth_mm(3000.0, 6500.0);
  std::vector<Eigen::Vector2d> placed;
  std::vector<Eigen::Vector3d> markers_world_mm;
  while (static_cast<int>(markers_world_mm.size()) < num_markers) {
    const Eigen::Vector2d pixel(u_px(rng), v_px(rng));
    const bool crowded = std::any_of(placed.begin(), placed.end(), [&](const Eigen::Vector2d& p) {
      return (p - pixel).norm() < 24.0;
    });
    if (crowded) continue;
    const auto ray = camera.RayDirectionInWorld(pixel);
    if (!ray) continue;
    const double depth = depth_mm(rng);
    markers_world_mm.push_back(camera.center_in_world() + *ray * (depth / ray->z()));
    placed.push_back(pixel);
  }
  const mocap::sim::RenderOptions render_options;  // Defaults: read noise and strays on.
  const mocap::sim::Renderer renderer(render_options, /*seed=*/7);
  auto frame = std::make_unique<BenchFrame>();
  frame->pixels.assign(static_cast<size_t>(kWidth) * kHeight, 0);
  std::vector<mocap::sim::MarkerView> truth;
  renderer.Render(camera, 0, 0, markers_world_mm, {}, frame->pixels.data(), kWidth, &truth);
  frame->visible_markers = static_cast<int>(
      std::count_if(truth.begin(), truth.end(), [](const auto& view) { return view.visible; }));
  slot = std::move(frame);
  return *slot;
}

void SetThroughput(benchmark::State& state) {
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * kWidth * kHeight);
}

// Our detector; the setup checks that it finds the rendered markers before timing it.
void DetectOurs(benchmark::State& state, ScanPath scan, bool adaptive = false) {
  const BenchFrame& frame = FrameWithMarkers(static_cast<int>(state.range(0)));
  DetectorOptions options;
  options.scan = scan;
  options.adaptive_threshold = adaptive;
  MarkerDetector detector(options);
  std::vector<mocap::Centroid> centroids;
  detector.Detect(frame.View(), &centroids);
  if (static_cast<double>(centroids.size()) < 0.8 * frame.visible_markers) {
    state.SkipWithError(("found " + std::to_string(centroids.size()) + " of " +
                         std::to_string(frame.visible_markers) + " visible markers")
                            .c_str());
    return;
  }
  for (auto _ : state) {
    detector.Detect(frame.View(), &centroids);
    benchmark::DoNotOptimize(centroids.data());
    benchmark::ClobberMemory();
  }
  state.counters["centroids"] = static_cast<double>(centroids.size());
  state.counters["visible"] = frame.visible_markers;
  state.SetLabel(mocap::acquisition::ScanPathName(detector.scan_path()));
  SetThroughput(state);
}

void Detect_Ours(benchmark::State& state) { DetectOurs(state, ScanPath::kAuto); }
void Detect_Ours_Scalar(benchmark::State& state) { DetectOurs(state, ScanPath::kScalar); }
void Detect_Ours_Sse2(benchmark::State& state) { DetectOurs(state, ScanPath::kSse2); }
// With the adaptive threshold (default tiles of 128 x 64 px): the per-frame background
// estimate, the tiled scan and the per-tile weights, on the same frames.
void Detect_OursAdaptive(benchmark::State& state) { DetectOurs(state, ScanPath::kAuto, true); }

// The usual OpenCV way: binary threshold, 8-connected components with statistics, then the
// intensity-weighted (I - threshold) centre of each component from its labels, visiting only
// its bounding box. OpenCV's default threading is left on (its parallel labelling uses every
// core, ours one core per camera), so the comparison favours OpenCV.
void Detect_OpenCvCcl(benchmark::State& state) {
  const BenchFrame& frame = FrameWithMarkers(static_cast<int>(state.range(0)));
  const cv::Mat image = frame.Mat();
  cv::Mat binary, labels, stats, centres;
  std::vector<double> sum_w, sum_wx, sum_wy;
  int found = 0;
  for (auto _ : state) {
    cv::threshold(image, binary, kThreshold, 255, cv::THRESH_BINARY);
    const int count = cv::connectedComponentsWithStats(binary, labels, stats, centres, 8, CV_32S);
    sum_w.assign(static_cast<size_t>(count), 0.0);
    sum_wx.assign(static_cast<size_t>(count), 0.0);
    sum_wy.assign(static_cast<size_t>(count), 0.0);
    found = 0;
    for (int label = 1; label < count; ++label) {
      const int left = stats.at<int>(label, cv::CC_STAT_LEFT);
      const int top = stats.at<int>(label, cv::CC_STAT_TOP);
      const int width = stats.at<int>(label, cv::CC_STAT_WIDTH);
      const int height = stats.at<int>(label, cv::CC_STAT_HEIGHT);
      const int area = stats.at<int>(label, cv::CC_STAT_AREA);
      if (area < 3 || area > 5000) continue;
      const auto k = static_cast<size_t>(label);
      for (int y = top; y < top + height; ++y) {
        const int* label_row = labels.ptr<int>(y);
        const uint8_t* row = image.ptr<uint8_t>(y);
        for (int x = left; x < left + width; ++x) {
          if (label_row[x] != label) continue;
          const double w = row[x] - kThreshold;
          sum_w[k] += w;
          sum_wx[k] += w * x;
          sum_wy[k] += w * y;
        }
      }
      if (sum_w[k] > 0) ++found;
    }
    benchmark::DoNotOptimize(sum_wx.data());
    benchmark::DoNotOptimize(sum_wy.data());
    benchmark::ClobberMemory();
  }
  state.counters["centroids"] = found;
  SetThroughput(state);
}

// cv::SimpleBlobDetector set for bright blobs: thresholds from our threshold up in three steps,
// area and inertia (roundness) filters like ours, colour 255.
void Detect_OpenCvSimpleBlob(benchmark::State& state) {
  const BenchFrame& frame = FrameWithMarkers(static_cast<int>(state.range(0)));
  const cv::Mat image = frame.Mat();
  cv::SimpleBlobDetector::Params params;
  params.filterByColor = true;
  params.blobColor = 255;
  params.minThreshold = static_cast<float>(kThreshold);
  params.maxThreshold = static_cast<float>(kThreshold + 60);
  params.thresholdStep = 20;
  params.minRepeatability = 1;
  params.minDistBetweenBlobs = 2;
  params.filterByArea = true;
  params.minArea = 3;
  params.maxArea = 5000;
  params.filterByCircularity = false;
  params.filterByConvexity = false;
  params.filterByInertia = true;
  params.minInertiaRatio = 0.04f;  // Squared roundness 0.2, as our min_roundness.
  const cv::Ptr<cv::SimpleBlobDetector> detector = cv::SimpleBlobDetector::create(params);
  std::vector<cv::KeyPoint> keypoints;
  for (auto _ : state) {
    detector->detect(image, keypoints);
    benchmark::DoNotOptimize(keypoints.data());
    benchmark::ClobberMemory();
  }
  state.counters["centroids"] = static_cast<double>(keypoints.size());
  SetThroughput(state);
}

// Sum of every byte: _mm_sad_epu8 adds 8-byte groups into 64-bit lanes, so 16 bytes cost one
// load and one add; four accumulators keep the loads in flight.
uint64_t SumBytes(const uint8_t* data, size_t size) {
  size_t i = 0;
  uint64_t total = 0;
#if defined(__x86_64__) || defined(__i386__)
  const __m128i zero = _mm_setzero_si128();
  __m128i acc0 = zero, acc1 = zero, acc2 = zero, acc3 = zero;
  for (; i + 64 <= size; i += 64) {
    const auto* p = reinterpret_cast<const __m128i*>(data + i);
    acc0 = _mm_add_epi64(acc0, _mm_sad_epu8(_mm_loadu_si128(p), zero));
    acc1 = _mm_add_epi64(acc1, _mm_sad_epu8(_mm_loadu_si128(p + 1), zero));
    acc2 = _mm_add_epi64(acc2, _mm_sad_epu8(_mm_loadu_si128(p + 2), zero));
    acc3 = _mm_add_epi64(acc3, _mm_sad_epu8(_mm_loadu_si128(p + 3), zero));
  }
  const __m128i acc = _mm_add_epi64(_mm_add_epi64(acc0, acc1), _mm_add_epi64(acc2, acc3));
  total = static_cast<uint64_t>(_mm_cvtsi128_si64(acc)) +
          static_cast<uint64_t>(_mm_cvtsi128_si64(_mm_unpackhi_epi64(acc, acc)));
#endif
  for (; i < size; ++i) total += data[i];
  return total;
}

#if defined(__x86_64__) || defined(__i386__)
// The same with 32-byte vectors, so the floor is as wide as our widest scan path.
__attribute__((target("avx2"))) uint64_t SumBytesAvx2(const uint8_t* data, size_t size) {
  size_t i = 0;
  const __m256i zero = _mm256_setzero_si256();
  __m256i acc0 = zero, acc1 = zero, acc2 = zero, acc3 = zero;
  for (; i + 128 <= size; i += 128) {
    const auto* p = reinterpret_cast<const __m256i*>(data + i);
    acc0 = _mm256_add_epi64(acc0, _mm256_sad_epu8(_mm256_loadu_si256(p), zero));
    acc1 = _mm256_add_epi64(acc1, _mm256_sad_epu8(_mm256_loadu_si256(p + 1), zero));
    acc2 = _mm256_add_epi64(acc2, _mm256_sad_epu8(_mm256_loadu_si256(p + 2), zero));
    acc3 = _mm256_add_epi64(acc3, _mm256_sad_epu8(_mm256_loadu_si256(p + 3), zero));
  }
  alignas(32) uint64_t lanes[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes),
                     _mm256_add_epi64(_mm256_add_epi64(acc0, acc1), _mm256_add_epi64(acc2, acc3)));
  uint64_t total = lanes[0] + lanes[1] + lanes[2] + lanes[3];
  for (; i < size; ++i) total += data[i];
  return total;
}
#endif

void MemoryPass(benchmark::State& state) {
  const BenchFrame& frame = FrameWithMarkers(static_cast<int>(state.range(0)));
  bool avx2 = false;
#if defined(__x86_64__) || defined(__i386__)
  avx2 = __builtin_cpu_supports("avx2");
#endif
  for (auto _ : state) {
#if defined(__x86_64__) || defined(__i386__)
    if (avx2) {
      benchmark::DoNotOptimize(SumBytesAvx2(frame.pixels.data(), frame.pixels.size()));
      continue;
    }
#endif
    benchmark::DoNotOptimize(SumBytes(frame.pixels.data(), frame.pixels.size()));
  }
  state.SetLabel(avx2 ? "avx2" : "sse2");
  SetThroughput(state);
}

}  // namespace

BENCHMARK(Detect_Ours)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(Detect_OursAdaptive)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(Detect_Ours_Sse2)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(Detect_Ours_Scalar)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(Detect_OpenCvCcl)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(Detect_OpenCvSimpleBlob)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);
BENCHMARK(MemoryPass)->Arg(50)->Arg(200)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
