// SPDX-License-Identifier: Apache-2.0
// The shared capture pipeline: camera matching, the frame-set loop, progress, take assembly.
#include "apps/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>

#include <unistd.h>

namespace mocap::apps {

TrackerOptions PipelineOptions::TrackerForTake() const {
  TrackerOptions t = tracker;
  if (t.rate_hz == 0) t.rate_hz = capture.fps;
  return t;
}

Status PipelineOptions::Check() const {
  if (Status s = capture.Check(); !s.ok()) return s;
  if (Status s = reconstruct.Check(); !s.ok()) return s;
  if (tracker.rate_hz != 0 && tracker.rate_hz != capture.fps) {
    return Status::Error("pipeline: tracker rate_hz (" + std::to_string(tracker.rate_hz) +
                         " Hz) differs from the capture's fps (" + std::to_string(capture.fps) +
                         " Hz); leave it 0 to track at the capture's rate");
  }
  return TrackerForTake().Check();
}

void ConfigureReconstruction(const Calibration& calibration, double marker_diameter_mm,
                             const RigConfig* rig, PipelineOptions* options) {
  options->reconstruct =
      triangulation::ReconstructorOptionsForCalibration(calibration, marker_diameter_mm);
  if (rig != nullptr && rig->volume_world_mm) {
    options->reconstruct.volume_box_world_mm = rig->volume_world_mm;
  }
  options->reconstruct_from_rig = true;
}

StatusOr<CaptureRunResult> RunCapture(acquisition::CameraBackend& backend,
                                      const std::vector<std::string>& names,
                                      const std::vector<std::pair<int, int>>& sizes,
                                      const CaptureRunOptions& options,
                                      const std::function<void(const FrameSet2D&)>& on_frame_set) {
  if (Status s = options.capture.Check(); !s.ok()) return s;
  const auto wall_start = std::chrono::steady_clock::now();

  // Match the backend's cameras by name.
  std::map<std::string, std::string> id_by_name;
  for (const auto& info : backend.ListCameras()) id_by_name[info.name] = info.id;
  std::vector<std::unique_ptr<acquisition::Camera>> cameras;
  for (size_t i = 0; i < names.size(); ++i) {
    const auto it = id_by_name.find(names[i]);
    if (it == id_by_name.end()) {
      std::string known;
      for (const auto& [name, id] : id_by_name) known += (known.empty() ? "" : ", ") + name;
      return Status::Error("camera '" + names[i] + "' is not offered by the '" + backend.name() +
                           "' backend (it has: " + (known.empty() ? "none" : known) + ")");
    }
    auto camera = backend.OpenCamera(it->second);
    if (!camera.ok()) return Status::Error("camera '" + names[i] + "': " + camera.message());
    const auto& info = (*camera)->info();
    if (i < sizes.size() && (info.width != sizes[i].first || info.height != sizes[i].second)) {
      return Status::Error("camera '" + names[i] + "': images are " + std::to_string(info.width) +
                           "x" + std::to_string(info.height) + " but the calibration says " +
                           std::to_string(sizes[i].first) + "x" + std::to_string(sizes[i].second));
    }
    cameras.push_back(std::move(camera).value());
  }

  auto session = acquisition::CaptureSession::Start(std::move(cameras), options.capture);
  if (!session.ok()) return session.status();

  CaptureRunResult result;
  FrameSet2D set2d;
  auto last_progress = std::chrono::steady_clock::now();
  // On a terminal the progress line rewrites itself twice a second; in a log (CI, a pipe) a
  // plain line every five seconds.
  const bool terminal = isatty(fileno(stderr)) != 0;
  const auto progress_period = std::chrono::milliseconds(terminal ? 500 : 5000);
  const char* const line_start = terminal ? "\r" : "";
  const char* const line_end = terminal ? "   " : "\n";
  int64_t spread_sets = 0;
  double spread_sum_us = 0.0;
  const auto handle = [&](const FrameSet2D& set) {
    ++result.frame_sets;
    if (set.NumPresent() < static_cast<int>(names.size())) ++result.incomplete_frame_sets;
    if (set.NumPresent() >= 2) {
      TimeNs first = 0, last = 0;
      bool any = false;
      for (const CameraCentroids& c : set.cameras) {
        if (!c.present) continue;
        first = any ? std::min(first, c.device_timestamp_ns) : c.device_timestamp_ns;
        last = any ? std::max(last, c.device_timestamp_ns) : c.device_timestamp_ns;
        any = true;
      }
      const double spread_us = static_cast<double>(last - first) * 1e-3;
      spread_sum_us += spread_us;
      ++spread_sets;
      result.set_spread_max_us = std::max(result.set_spread_max_us, spread_us);
      result.set_spread_mean_us = spread_sum_us / static_cast<double>(spread_sets);
    }
    if (on_frame_set) on_frame_set(set);
    const auto now = std::chrono::steady_clock::now();
    if (options.progress && now - last_progress > progress_period) {
      last_progress = now;
      const double elapsed = std::chrono::duration<double>(now - wall_start).count();
      std::string detail = options.progress_detail ? options.progress_detail() : "";
      // Stream health, once anything was lost or arrived incomplete (network cameras).
      int64_t lost = 0, incomplete = 0, away = 0;
      for (const auto& c : (*session)->camera_stats()) {
        lost += c.camera.dropped_by_device + c.camera.dropped_by_queue +
                c.camera.lost_while_disconnected;
        incomplete += c.camera.incomplete;
        away += c.camera.disconnects - c.camera.reconnects;
      }
      if (lost > 0 || incomplete > 0 || away > 0) {
        detail += "  lost " + std::to_string(lost) + " (incomplete " + std::to_string(incomplete) +
                  ")" + (away > 0 ? ", " + std::to_string(away) + " camera(s) away" : "");
      }
      if (options.expected_frames > 0) {
        std::fprintf(stderr, "%s  frame %lld/%lld (%3.0f%%)  %s  %.1f s%s", line_start,
                     static_cast<long long>(result.frame_sets),
                     static_cast<long long>(options.expected_frames),
                     100.0 * static_cast<double>(result.frame_sets) /
                         static_cast<double>(options.expected_frames),
                     detail.c_str(), elapsed, line_end);
      } else {
        std::fprintf(stderr, "%s  frame %lld  %s  %.1f s%s", line_start,
                     static_cast<long long>(result.frame_sets), detail.c_str(), elapsed, line_end);
      }
    }
  };
  while (options.max_frame_sets <= 0 || result.frame_sets < options.max_frame_sets) {
    if ((*session)->Next(100'000'000, &set2d)) {
      handle(set2d);
      continue;
    }
    if ((*session)->Finished()) {
      while ((*session)->Next(0, &set2d)) handle(set2d);
      break;
    }
  }
  (*session)->Stop();
  if (options.progress && terminal) std::fprintf(stderr, "\n");
  result.cameras = (*session)->camera_stats();
  result.assembler = (*session)->assembler_stats();
  result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

StatusOr<PipelineResult> RunPipeline(acquisition::CameraBackend& backend,
                                     const std::vector<CameraModel>& calibration,
                                     const PipelineOptions& options,
                                     const FrameSetCallback& on_frame_set) {
  if (Status s = options.Check(); !s.ok()) return s;
  std::vector<std::string> names;
  std::vector<std::pair<int, int>> sizes;
  for (const CameraModel& model : calibration) {
    names.push_back(model.name());
    sizes.emplace_back(model.intrinsics().width, model.intrinsics().height);
  }
  if (!options.reconstruct_from_rig) {
    std::fprintf(stderr,
                 "mocap: reconstruction options were not set from the rig's calibration and "
                 "marker set (apps::ConfigureReconstruction); using %s\n",
                 triangulation::DescribeGates(options.reconstruct).c_str());
  }
  triangulation::Reconstructor reconstructor(calibration, options.reconstruct);
  Tracker tracker(options.TrackerForTake());
  PipelineResult result;
  FrameSet3D set3d;
  std::vector<Eigen::Vector3d> predicted;
  double reconstruct_seconds = 0.0;
  CaptureRunOptions capture;
  capture.capture = options.capture;
  capture.expected_frames = options.expected_frames;
  capture.progress = options.progress;
  capture.progress_detail = [&set3d] { return std::to_string(set3d.points.size()) + " points"; };
  auto run = RunCapture(backend, names, sizes, capture, [&](const FrameSet2D& set) {
    const auto t0 = std::chrono::steady_clock::now();
    tracker.Predict(&predicted);
    reconstructor.Reconstruct(set, &set3d, predicted);
    reconstruct_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    tracker.AddFrame(set3d);
    result.points += static_cast<int64_t>(set3d.points.size());
    if (on_frame_set) on_frame_set(set, set3d);
  });
  if (!run.ok()) return run.status();
  result.frame_sets = run->frame_sets;
  result.incomplete_frame_sets = run->incomplete_frame_sets;
  result.set_spread_mean_us = run->set_spread_mean_us;
  result.set_spread_max_us = run->set_spread_max_us;
  result.cameras = std::move(run->cameras);
  result.assembler = run->assembler;
  result.reconstructor = reconstructor.stats();
  result.gates = triangulation::DescribeGates(options.reconstruct);
  result.trajectories = tracker.trajectories();
  result.reconstruct_seconds = reconstruct_seconds;
  result.wall_seconds = run->wall_seconds;
  return result;
}

std::string FirstCameraError(const std::vector<acquisition::CameraRunStats>& cameras) {
  for (const auto& camera : cameras) {
    if (!camera.error.empty()) return "camera '" + camera.name + "': " + camera.error;
  }
  return "";
}

std::string FirstCameraError(const PipelineResult& result) {
  return FirstCameraError(result.cameras);
}

MarkerTake TakeFromTrajectories(const std::vector<Trajectory>& trajectories, int64_t num_frames,
                                double rate_hz) {
  MarkerTake take;
  take.rate_hz = rate_hz;
  take.first_frame = 1;
  for (const Trajectory& t : trajectories) take.labels.push_back(t.label);
  take.Resize(num_frames);
  for (int p = 0; p < static_cast<int>(trajectories.size()); ++p) {
    const Trajectory& t = trajectories[p];
    for (int64_t f = 0; f < num_frames; ++f) {
      const int64_t i = f - t.first_frame;
      if (i < 0 || i >= static_cast<int64_t>(t.residuals_mm.size()) || !t.Valid(i)) continue;
      MarkerTake::Sample& s = take.at(f, p);
      s.position_mm = t.positions_world_mm[i].cast<float>();
      s.residual_mm = static_cast<float>(t.residuals_mm[i]);
      s.camera_mask = t.camera_masks[i];
    }
  }
  return take;
}

}  // namespace mocap::apps
