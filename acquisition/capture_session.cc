// SPDX-License-Identifier: Apache-2.0
// Per-camera detection workers feeding the frame-set assembler.
#include "acquisition/capture_session.h"

#include <ctime>

#include <spdlog/spdlog.h>

namespace mocap::acquisition {

namespace {

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::shared_ptr<spdlog::logger> Log() {
  static auto logger = [] {
    auto existing = spdlog::get("acquisition.session");
    if (existing) return existing;
    auto l = spdlog::default_logger()->clone("acquisition.session");
    spdlog::register_logger(l);
    return l;
  }();
  return logger;
}

}  // namespace

Status CaptureSessionOptions::Check() const {
  if (Status s = camera.Check(); !s.ok()) return s;
  if (Status s = detector.Check(); !s.ok()) return s;
  if (!(fps > 0)) return Status::Error("capture: fps must be > 0");
  if (!(wait_timeout_ns > 0)) return Status::Error("capture: wait_timeout_ns must be > 0");
  return Status::Ok();
}

CaptureSession::CaptureSession(std::vector<std::unique_ptr<Camera>> cameras,
                               const CaptureSessionOptions& options)
    : options_(options), cameras_(std::move(cameras)) {}

StatusOr<std::unique_ptr<CaptureSession>> CaptureSession::Start(
    std::vector<std::unique_ptr<Camera>> cameras, const CaptureSessionOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  if (cameras.empty()) return Status::Error("capture: no cameras to start");
  if (static_cast<int>(cameras.size()) > kMaxCameras) {
    return Status::Error("capture: at most " + std::to_string(kMaxCameras) + " cameras");
  }
  std::unique_ptr<CaptureSession> session(new CaptureSession(std::move(cameras), options));
  AssemblerOptions assembler;
  assembler.num_cameras = session->num_cameras();
  assembler.fps = options.fps;
  assembler.tolerance_fraction = options.tolerance_fraction;
  // Lossless playback never drops, so a set waits for every camera that has not ended; live
  // capture emits incomplete sets rather than hold fast cameras back.
  assembler.max_pending_sets = options.camera.lossless ? 0 : options.max_pending_sets;
  if (Status s = assembler.Check(); !s.ok()) return s;
  session->assembler_ = std::make_unique<FrameSetAssembler>(assembler);
  if (!options.masks.empty() && options.masks.size() != session->cameras_.size()) {
    return Status::Error("capture: masks has " + std::to_string(options.masks.size()) +
                         " entries for " + std::to_string(session->cameras_.size()) +
                         " cameras (give one per camera, or none)");
  }
  for (size_t i = 0; i < options.masks.size(); ++i) {
    const StaticMask& mask = options.masks[i];
    const CameraInfo& info = session->cameras_[i]->info();
    if (!mask.empty() && (mask.width() != info.width || mask.height() != info.height)) {
      return Status::Error("camera '" + info.name + "': static mask is " +
                           std::to_string(mask.width()) + "x" + std::to_string(mask.height()) +
                           " but the camera delivers " + std::to_string(info.width) + "x" +
                           std::to_string(info.height) + " (learn it again for this camera)");
    }
  }
  session->stats_.resize(session->cameras_.size());
  for (size_t i = 0; i < session->cameras_.size(); ++i) {
    Camera& camera = *session->cameras_[i];
    session->stats_[i].name = camera.info().name;
    if (Status s = camera.Configure(options.camera); !s.ok()) {
      return Status::Error("camera '" + camera.info().name + "': cannot configure: " + s.message());
    }
    session->stats_[i].applied_settings = camera.applied_settings();
    session->stats_[i].configuration_warnings = camera.configuration_warnings();
    for (const std::string& warning : session->stats_[i].configuration_warnings) {
      Log()->warn("{}", warning);
    }
  }
  for (size_t i = 0; i < session->cameras_.size(); ++i) {
    Camera& camera = *session->cameras_[i];
    if (Status s = camera.Start(); !s.ok()) {
      session->Stop();
      return Status::Error("camera '" + camera.info().name + "': cannot start: " + s.message());
    }
  }
  session->running_workers_ = session->num_cameras();
  for (int i = 0; i < session->num_cameras(); ++i) {
    session->workers_.emplace_back([s = session.get(), i] { s->Worker(i); });
  }
  return session;
}

CaptureSession::~CaptureSession() { Stop(); }

void CaptureSession::Worker(int camera_index) {
  Camera& camera = *cameras_[camera_index];
  // A camera that sends 10- or 12-bit words says so; the detector scales its levels to them.
  DetectorOptions detector_options = options_.detector;
  if (camera.info().format == PixelFormat::kMono16 && camera.info().significant_bits > 8) {
    detector_options.mono16_bits = camera.info().significant_bits;
  }
  MarkerDetector detector(detector_options);
  const StaticMask* mask = static_cast<size_t>(camera_index) < options_.masks.size()
                               ? &options_.masks[static_cast<size_t>(camera_index)]
                               : nullptr;
  std::vector<Centroid> centroids;
  centroids.reserve(256);
  Frame frame;
  std::string error;
  // Counted locally and published under the lock once per frame, so camera_stats() may be
  // called at any time.
  CameraRunStats local;
  const auto publish = [&] {
    const std::lock_guard<std::mutex> lock(stats_mutex_);
    CameraRunStats& stats = stats_[camera_index];
    stats.frames_detected = local.frames_detected;
    stats.centroids = local.centroids;
    stats.masked_centroids = local.masked_centroids;
    stats.detect_seconds = local.detect_seconds;
    stats.camera = camera.stats();
    if (!error.empty()) stats.error = error;
  };
  while (!stopping_) {
    const WaitResult result = camera.WaitFrame(options_.wait_timeout_ns, &frame);
    if (result == WaitResult::kTimeout) continue;
    if (result == WaitResult::kEndOfStream) break;
    if (result == WaitResult::kError) {
      error = camera.last_error();
      Log()->error("camera '{}' failed: {}; the rig continues without it", camera.info().name,
                   error);
      break;
    }
    const double t0 = ThreadCpuSeconds();
    detector.Detect(frame.image, &centroids);
    // The mask is part of detection (a firmware would apply it there), so it is timed with it.
    if (mask != nullptr) local.masked_centroids += mask->Apply(&centroids);
    local.detect_seconds += ThreadCpuSeconds() - t0;
    ++local.frames_detected;
    local.centroids += static_cast<int64_t>(centroids.size());
    const FrameId frame_id = frame.frame_id;
    const TimeNs timestamp = frame.device_timestamp_ns;
    camera.ReleaseFrame(frame);
    assembler_->Add(camera_index, frame_id, timestamp, centroids);
    publish();
  }
  publish();
  assembler_->EndOfStream(camera_index);
  --running_workers_;
}

bool CaptureSession::Next(TimeNs timeout_ns, FrameSet2D* out) {
  return assembler_->Next(timeout_ns, out);
}

bool CaptureSession::Finished() const { return running_workers_ == 0 && assembler_->Done(); }

void CaptureSession::Stop() {
  stopping_ = true;
  for (auto& camera : cameras_) camera->Stop();
  for (auto& worker : workers_) {
    if (worker.joinable()) worker.join();
  }
}

std::vector<CameraRunStats> CaptureSession::camera_stats() const {
  const std::lock_guard<std::mutex> lock(stats_mutex_);
  return stats_;
}

}  // namespace mocap::acquisition
