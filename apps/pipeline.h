// SPDX-License-Identifier: Apache-2.0
// The capture pipeline shared by `mocap demo` (simulated rig) and `mocap reconstruct` (image
// sequences): cameras -> detection -> frame-set assembly -> reconstruction -> tracking.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "acquisition/capture_session.h"
#include "core/calibration_io.h"
#include "core/camera.h"
#include "core/marker_take.h"
#include "core/rig_config.h"
#include "core/status.h"
#include "core/tracker.h"
#include "core/types.h"
#include "triangulation/reconstructor.h"

namespace mocap::apps {

struct PipelineOptions {
  acquisition::CaptureSessionOptions capture;
  // Gates, marker separation and volume: set them from the rig with ConfigureReconstruction.
  // Left as they are (the default pixel noise's gates, 14.5 mm markers, the cameras' reach),
  // RunPipeline says so once on stderr.
  triangulation::ReconstructorOptions reconstruct;
  bool reconstruct_from_rig = false;  // Set by ConfigureReconstruction.
  // Physical gates; rate_hz 0 (the default) takes the capture's fps, the take's frame rate.
  TrackerOptions tracker;
  int64_t expected_frames = 0;  // For the progress line; 0 when unknown.
  bool progress = true;         // Progress line on stderr.

  // The tracker options RunPipeline uses: `tracker` with rate_hz taken from capture.fps when 0.
  TrackerOptions TrackerForTake() const;
  // The parts' checks, and a tracker rate (when given) equal to the capture's.
  Status Check() const;
};

// Sets options->reconstruct for a rig: ReconstructorOptionsForCalibration (gates as multiples
// of the calibration's measured pixel noise, or the default noise with a warning; the floor
// bounds the volume when the calibration's world is the floor frame), the minimum point
// separation and the cameras' reach from `marker_diameter_mm` (the marker set's), and rig.toml's
// [volume] box as the volume when `rig` is given and has one.
void ConfigureReconstruction(const Calibration& calibration, double marker_diameter_mm,
                             const RigConfig* rig, PipelineOptions* options);

struct PipelineResult {
  int64_t frame_sets = 0;
  int64_t incomplete_frame_sets = 0;
  double set_spread_mean_us = 0.0;  // As CaptureRunResult's.
  double set_spread_max_us = 0.0;
  int64_t points = 0;
  std::vector<Trajectory> trajectories;
  std::vector<acquisition::CameraRunStats> cameras;
  acquisition::AssemblerStats assembler;
  // reconstructor.rejected_outside_volume: points the volume rejected (see ReconstructorStats).
  triangulation::ReconstructorStats reconstructor;
  std::string gates;  // triangulation::DescribeGates of the options used.
  double wall_seconds = 0.0;
  double reconstruct_seconds = 0.0;
};

// A capture run without reconstruction: cameras -> detection -> frame sets (what a wand wave or
// a floor take records). RunPipeline is built on it, so both share one code path.
struct CaptureRunOptions {
  acquisition::CaptureSessionOptions capture;
  int64_t expected_frames = 0;  // For the progress line; 0 when unknown.
  // Stop after this many frame sets (live cameras never end their stream); 0: run to the end.
  int64_t max_frame_sets = 0;
  bool progress = true;  // Progress line on stderr.
  // Extra text for the progress line (e.g. "312 points", or wand coverage); may be empty.
  std::function<std::string()> progress_detail;
};

struct CaptureRunResult {
  int64_t frame_sets = 0;
  int64_t incomplete_frame_sets = 0;
  // Spread of a frame set's timestamps (latest minus earliest camera of the set): how far apart
  // the rig's cameras stamped one instant (device clocks; host receive times for free-running
  // network cameras). Mean and largest over the sets with two cameras or more.
  double set_spread_mean_us = 0.0;
  double set_spread_max_us = 0.0;
  std::vector<acquisition::CameraRunStats> cameras;
  acquisition::AssemblerStats assembler;
  double wall_seconds = 0.0;
};

// Opens the cameras of `backend` called `names` (camera i of the frame sets is names[i]),
// checks their image sizes against `sizes` (width, height; skipped when empty) and runs them
// to the end of the stream, calling `on_frame_set` for every frame set in order. A camera that
// fails during the run does not stop the others; its error is in result.cameras[i].error.
StatusOr<CaptureRunResult> RunCapture(acquisition::CameraBackend& backend,
                                      const std::vector<std::string>& names,
                                      const std::vector<std::pair<int, int>>& sizes,
                                      const CaptureRunOptions& options,
                                      const std::function<void(const FrameSet2D&)>& on_frame_set);

// The first camera failure of a capture ("camera 'cam_4': <error>"), or "" when none failed.
std::string FirstCameraError(const std::vector<acquisition::CameraRunStats>& cameras);

// Called for every frame set in order, with its reconstruction.
using FrameSetCallback = std::function<void(const FrameSet2D&, const FrameSet3D&)>;

// Opens every camera of `backend` named in `calibration` (matched by name; camera i of the
// frame sets is calibration.cameras[i]) and runs the pipeline to the end of the stream. A
// camera that fails during the run does not stop the others (a live rig keeps capturing);
// its error is in result.cameras[i].error and FirstCameraError() for the caller to judge.
StatusOr<PipelineResult> RunPipeline(acquisition::CameraBackend& backend,
                                     const std::vector<CameraModel>& calibration,
                                     const PipelineOptions& options,
                                     const FrameSetCallback& on_frame_set = {});

// The first camera failure of a run ("camera 'cam_4': <error>"), or "" when none failed.
std::string FirstCameraError(const PipelineResult& result);

// The unlabeled trajectories as a take for the exporters.
MarkerTake TakeFromTrajectories(const std::vector<Trajectory>& trajectories, int64_t num_frames,
                                double rate_hz);

}  // namespace mocap::apps
