// SPDX-License-Identifier: Apache-2.0
// The studio workflow shared by `mocap calibrate` and `mocap demo`: record a take's 2D frame
// sets to its raw store, solve the wand wave, solve the floor, and compare a calibration with
// the simulator's truth.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "acquisition/camera_backend.h"
#include "acquisition/marker_detector.h"
#include "apps/pipeline.h"
#include "core/calibration_io.h"
#include "core/calibration_target.h"
#include "core/camera.h"
#include "core/rig_config.h"
#include "core/status.h"
#include "core/types.h"
#include "firmware_sim/sim_world.h"
#include "triangulation/floor_calibration.h"
#include "triangulation/reconstructor.h"
#include "triangulation/wand_calibration.h"
#include "triangulation/wand_detect.h"

namespace mocap::apps {

// rig.toml of the simulated rig of `world` as a studio would write it before calibrating: the
// cameras' names and image sizes, the rig's nominal focal length scaled by
// (1 + focal_error_fraction), principal point at the image centre, no distortion.
RigConfig MakeSimRigConfig(const sim::SimWorld& world, double focal_error_fraction);

// Studio workflow, before any take: learns every camera's static-reflection mask (strays, the
// other cameras' strobes and their floor images) from kEmptyVolumeFrames frames of the empty
// volume of `world_options`' rig (same seed: same lights, nobody in the volume), pulled through
// the ordinary camera interface, with the detector's threshold; saves them as
// `folder`/masks/cam_<i>.pgm (8-bit PGM, 255 = masked) and names them in `rig` (relative to
// `folder`, where its rig.toml goes; rig->folder is set to it). Returns the names written.
inline constexpr int kEmptyVolumeFrames = 10;
StatusOr<std::vector<std::string>> LearnSimMasks(const sim::SimWorldOptions& world_options,
                                                 const std::string& folder,
                                                 const acquisition::DetectorOptions& detector,
                                                 RigConfig* rig);

// The simulated studio a command asked for: with `ideal`, every imperfection off
// (SimWorldOptions::Ideal()), then each "KEY=VALUE" of `sim_options` (firmware_sim/sim_options.h,
// the commands' --sim). Errors name the option ("--sim shot_noise=maybe: ...").
Status ApplyStudioOptions(bool ideal, const std::vector<std::string>& sim_options,
                          sim::SimWorldOptions* world);

// The names, image sizes and nominal lenses of a rig's cameras.
std::vector<std::string> CameraNames(const RigConfig& rig);
std::vector<std::pair<int, int>> CameraSizes(const RigConfig& rig);
std::vector<Intrinsics> NominalIntrinsics(const RigConfig& rig);

// Loads the static-reflection masks rig.toml names (cameras without one stay unmasked). No
// masks at all gives an empty vector.
StatusOr<std::vector<acquisition::StaticMask>> LoadRigMasks(const RigConfig& rig);

struct RecordedTake {
  std::vector<FrameSet2D> frame_sets;
  CaptureRunResult capture;
  std::string raw_store_path;
};

// Records a take: runs the rig's cameras (`backend`) to the end of the stream and writes every
// frame set to `take_dir`/raw.sqlite (kind `kind`) and a copy of rig.toml beside it, keeping
// the frame sets in memory as well.
StatusOr<RecordedTake> RecordTake(acquisition::CameraBackend& backend, const RigConfig& rig,
                                  const std::string& take_dir, const std::string& kind,
                                  CaptureRunOptions options,
                                  const std::function<void(const FrameSet2D&)>& on_frame_set = {});

// Records a take of a simulated world through the `sim` backend, as RecordTake does for any
// backend: the rig's masks applied, frames pulled losslessly (the simulation runs faster than
// real time), a progress line with `progress_detail` unless !progress. Errors of a camera during
// the run fail the take.
StatusOr<RecordedTake> RecordSimTake(
    std::shared_ptr<const sim::SimWorld> world, const RigConfig& rig, const std::string& take_dir,
    const std::string& kind, bool progress,
    const std::function<std::string()>& progress_detail = {},
    const std::function<void(const FrameSet2D&)>& on_frame_set = {});

// The cameras of a rig.toml as one backend, for rigs of real cameras: listed by the rig's
// camera names, each opened with its own backend (`aravis`, …; created once per name from the
// built-in registry), its id and its [camera.settings] (with the rig's sync added for `aravis`
// when the table does not give one), and configured at its own exposure and gain. Mixed
// backends are allowed.
std::unique_ptr<acquisition::CameraBackend> MakeRigBackend(const RigConfig& rig);

// Records `seconds` of a rig of real cameras (MakeRigBackend) into `take_dir`, as RecordSimTake
// does for the simulated rig: the rig's masks, its rate, progress with `progress_detail`.
StatusOr<RecordedTake> RecordRigTake(
    const RigConfig& rig, const std::string& take_dir, const std::string& kind, double seconds,
    bool progress, const std::function<std::string()>& progress_detail = {},
    const std::function<void(const FrameSet2D&)>& on_frame_set = {});

// Reads a recorded take (take_dir/raw.sqlite); `kind` must match when not empty.
StatusOr<std::vector<FrameSet2D>> ReadTake(const std::string& take_dir, const std::string& kind,
                                           std::vector<std::string>* camera_names);

// Identifies the wand in every frame set.
std::vector<triangulation::WandSample> FindWand(const std::vector<FrameSet2D>& frame_sets,
                                                const triangulation::WandDetector& detector);

// OK when the wand solve solved every camera; otherwise an error naming the cameras it could not
// solve and why (a calibration with a camera left at its nominal pose would be wrong, not
// partial).
Status CheckAllCamerasSolved(const triangulation::WandCalibrationResult& result);

// Triangulates every frame set of a floor take with `cameras` and solves the floor frame.
StatusOr<triangulation::FloorResult> SolveFloorTake(const std::vector<FrameSet2D>& frame_sets,
                                                    const std::vector<CameraModel>& cameras,
                                                    const CalibrationTarget& target,
                                                    const triangulation::FloorOptions& options);

// RMS distance (px, 2D) of the identified wand marker centroids from their true projections:
// the noise floor the wand solve's reprojection RMS is judged against. `frame_sets` are those
// the samples were found in; frame k of camera c is the frame set's cameras[c].frame_id. Views
// with a marker more than 1 px from the truth are misidentifications (strays taken for the
// wand): left out of the RMS and counted in *misidentified_views.
double WandCentroidRmsePx(const std::vector<triangulation::WandSample>& samples,
                          const std::vector<FrameSet2D>& frame_sets, const sim::SimWorld& world,
                          int64_t* misidentified_views);

// A calibration against the truth of the same rig (cameras matched by index).
struct CalibrationErrors {
  double position_error_mm_max = 0.0;   // Camera centres.
  double rotation_error_deg_max = 0.0;  // Angle of R_solved * R_true^T.
  double focal_error_fraction_max = 0.0;
};
// `align` first moves the solved cameras rigidly onto the true ones (least squares over the
// camera centres and orientations): the errors of the wand solve alone, whose world frame is
// arbitrary. Without it, the absolute errors in the world frame (after the floor).
CalibrationErrors CompareCalibration(const std::vector<CameraModel>& solved,
                                     const std::vector<CameraModel>& truth, bool align);

}  // namespace mocap::apps
