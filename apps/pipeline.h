// SPDX-License-Identifier: Apache-2.0
// The capture pipeline shared by `mocap demo` (simulated rig) and `mocap reconstruct` (image
// sequences): cameras -> detection -> frame-set assembly -> reconstruction -> tracking.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "acquisition/capture_session.h"
#include "core/camera.h"
#include "core/marker_take.h"
#include "core/status.h"
#include "core/tracker.h"
#include "core/types.h"
#include "triangulation/reconstructor.h"

namespace mocap::apps {

struct PipelineOptions {
  acquisition::CaptureSessionOptions capture;
  triangulation::ReconstructorOptions reconstruct;
  TrackerOptions tracker;
  int64_t expected_frames = 0;  // For the progress line; 0 when unknown.
  bool progress = true;         // Progress line on stderr.

  Status Check() const;
};

struct PipelineResult {
  int64_t frame_sets = 0;
  int64_t incomplete_frame_sets = 0;
  int64_t points = 0;
  std::vector<Trajectory> trajectories;
  std::vector<acquisition::CameraRunStats> cameras;
  acquisition::AssemblerStats assembler;
  triangulation::ReconstructorStats reconstructor;
  double wall_seconds = 0.0;
  double reconstruct_seconds = 0.0;
};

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
