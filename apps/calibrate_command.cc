// SPDX-License-Identifier: Apache-2.0
// `mocap calibrate wand | floor | intrinsics`: the studio's calibration steps.
#include <cstdio>
#include <ctime>
#include <memory>
#include <string>

#include "apps/commands.h"
#include "apps/studio.h"
#include "core/calibration_io.h"
#include "firmware_sim/sim_backend.h"
#include "firmware_sim/sim_world.h"
#include "triangulation/intrinsics_calibration.h"

namespace mocap::apps {
namespace {

int Fail(const char* command, const std::string& message) {
  std::fprintf(stderr, "mocap calibrate %s: %s\n", command, message.c_str());
  return 1;
}

std::string TimedDir(const char* prefix) {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[64];
  std::strftime(buf, sizeof(buf), "-%Y%m%d-%H%M%S", &tm);
  return std::string("takes/") + prefix + buf;
}

// The simulated rig of a live calibration step: its world (for the sim backend and the truth)
// and rig.toml (given, or the simulator's with nominal lenses).
struct LiveRig {
  std::shared_ptr<const sim::SimWorld> world;
  RigConfig rig;
};

StatusOr<LiveRig> MakeLiveRig(const std::string& rig_path, sim::SimWorldOptions world_options) {
  LiveRig live;
  if (!rig_path.empty()) {
    auto rig = ReadRigConfig(rig_path);
    if (!rig.ok()) return rig.status();
    // A rig of real cameras (aravis, …) is captured as it is; the simulated rig needs a world.
    // Mixing the two in one live take is not supported.
    int simulated = 0;
    for (const RigCameraConfig& camera : rig->cameras) {
      simulated += camera.backend == sim::kSimBackendName ? 1 : 0;
    }
    if (simulated == 0) {
      live.rig = std::move(rig).value();
      return live;  // No world: nothing to compare with.
    }
    if (simulated != static_cast<int>(rig->cameras.size())) {
      return Status::Error(rig_path + ": a live take cannot mix simulated cameras (backend '" +
                           std::string(sim::kSimBackendName) + "') with real ones");
    }
    world_options.num_cameras = static_cast<int>(rig->cameras.size());
    world_options.fps = rig->rate_hz;
    live.rig = std::move(rig).value();
  }
  if (Status s = world_options.Check(); !s.ok()) return s;
  auto world = sim::SimWorld::Create(world_options);
  if (!world.ok()) return world.status();
  live.world = std::move(world).value();
  if (rig_path.empty()) live.rig = MakeSimRigConfig(*live.world, 0.05);
  return live;
}

// A studio masks its static lights before any take. The simulated rig made here (no --rig) has
// no masks yet: learn them from the empty volume into the take's folder, as mocap demo does. A
// given rig.toml keeps the masks it names.
Status MaskSimulatedRig(const std::string& rig_path, const sim::SimWorldOptions& world_options,
                        const std::string& record_dir, bool quiet, RigConfig* rig) {
  if (!rig_path.empty()) return Status::Ok();
  auto learned = LearnSimMasks(world_options, record_dir, acquisition::DetectorOptions{}, rig);
  if (!learned.ok()) return learned.status();
  if (!quiet) {
    std::fprintf(stderr,
                 "mocap calibrate: learned %zu static masks from the empty volume (%s/masks)\n",
                 learned->size(), record_dir.c_str());
  }
  return Status::Ok();
}

// The simulated calibration take of a live step: `scene` with the simulated rig's options, in
// the simulated studio the command asked for (--ideal, --sim).
StatusOr<sim::SimWorldOptions> LiveSceneOptions(const std::string& scene, int cameras, double fps,
                                                double seconds, uint64_t seed, bool ideal,
                                                const std::vector<std::string>& sim_options) {
  sim::SimWorldOptions options;
  if (Status s = ApplyStudioOptions(ideal, sim_options, &options); !s.ok()) return s;
  options.scene = scene;
  options.num_cameras = cameras;
  options.fps = fps;
  options.seconds = seconds;
  options.seed = seed;
  return options;
}

Calibration ToCalibration(const triangulation::WandCalibrationResult& result,
                          const std::string& source) {
  Calibration calibration;
  calibration.cameras = result.cameras;
  calibration.info["source"] = source;
  calibration.info["world_frame"] = "first camera (floor not set yet)";
  calibration.quality["reprojection_rms_px"] = result.report.reprojection_rms_px;
  calibration.quality["wand_length_error_mm_mean"] = result.report.wand_length_error_mm_mean;
  calibration.quality["wand_length_error_mm_std"] = result.report.wand_length_error_mm_std;
  calibration.quality["wand_frames_used"] = result.report.frames_used;
  calibration.info["rating"] = result.report.rig_rating;
  return calibration;
}

}  // namespace

int RunCalibrateWand(const CalibrateWandOptions& options) {
  const char* kCommand = "wand";
  auto wand = LoadBuiltinCalibrationTarget(options.wand);
  if (!wand.ok()) return Fail(kCommand, wand.message());
  if (wand->kind != TargetKind::kWand) {
    return Fail(kCommand, "'" + options.wand + "' is a floor frame, not a wand");
  }
  const triangulation::WandDetector detector(*wand, triangulation::WandDetectOptions{});

  RigConfig rig;
  std::vector<FrameSet2D> frame_sets;
  std::shared_ptr<const sim::SimWorld> world;  // Live simulated rig only.
  std::string source;
  if (!options.take_dir.empty()) {
    const std::string rig_path =
        options.rig_path.empty() ? options.take_dir + "/rig.toml" : options.rig_path;
    auto read_rig = ReadRigConfig(rig_path);
    if (!read_rig.ok()) return Fail(kCommand, read_rig.message());
    rig = std::move(read_rig).value();
    std::vector<std::string> names;
    auto take = ReadTake(options.take_dir, "wand", &names);
    if (!take.ok()) return Fail(kCommand, take.message());
    if (names != CameraNames(rig)) {
      return Fail(kCommand, "the cameras of " + options.take_dir +
                                "/raw.sqlite differ from those of " + rig_path);
    }
    frame_sets = std::move(take).value();
    source = "wand take " + options.take_dir;
  } else {
    StatusOr<sim::SimWorldOptions> scene =
        LiveSceneOptions("wand_wave", options.cameras, options.fps, options.seconds, options.seed,
                         options.ideal, options.sim_options);
    if (!scene.ok()) return Fail(kCommand, scene.message());
    sim::SimWorldOptions world_options = *scene;
    world_options.wand = options.wand;
    auto live = MakeLiveRig(options.rig_path, world_options);
    if (!live.ok()) return Fail(kCommand, live.message());
    world = live->world;
    rig = live->rig;
    triangulation::WandCoverage coverage(CameraNames(rig), NominalIntrinsics(rig), 6, 4);
    const std::string record_dir =
        options.record_dir.empty() ? TimedDir("wand") : options.record_dir;
    if (Status s =
            MaskSimulatedRig(options.rig_path, world_options, record_dir, options.quiet, &rig);
        !s.ok()) {
      return Fail(kCommand, s.message());
    }
    if (!options.quiet) {
      std::fprintf(stderr,
                   "mocap calibrate wand: recording %.0f s of wand wave on %d cameras -> %s\n",
                   options.seconds, static_cast<int>(rig.cameras.size()), record_dir.c_str());
    }
    const auto coverage_line = [&coverage] { return coverage.Line(); };
    const auto add_coverage = [&](const FrameSet2D& set) {
      coverage.Add(detector.FromFrameSet(set));
    };
    auto take = world != nullptr ? RecordSimTake(world, rig, record_dir, "wand", !options.quiet,
                                                 coverage_line, add_coverage)
                                 : RecordRigTake(rig, record_dir, "wand", options.seconds,
                                                 !options.quiet, coverage_line, add_coverage);
    if (!take.ok()) return Fail(kCommand, take.message());
    frame_sets = std::move(take->frame_sets);
    source = "wand take " + record_dir;
  }

  const std::vector<triangulation::WandSample> samples = FindWand(frame_sets, detector);
  if (!options.quiet) {
    std::fprintf(stderr, "mocap calibrate wand: the wand was identified in %zu of %zu frame sets\n",
                 samples.size(), frame_sets.size());
  }
  triangulation::WandCalibrationOptions solve_options;
  solve_options.max_frames = options.max_frames;
  const triangulation::CalibrationProgress progress = [&options](const std::string& line) {
    if (!options.quiet) std::fprintf(stderr, "  %s\n", line.c_str());
  };
  auto result = triangulation::CalibrateFromWand(samples, *wand, CameraNames(rig),
                                                 NominalIntrinsics(rig), solve_options, progress);
  if (!result.ok()) return Fail(kCommand, result.message());
  std::printf("%s", result->report.Table().c_str());
  for (const std::string& warning : result->report.warnings) {
    std::fprintf(stderr, "mocap calibrate wand: warning: %s\n", warning.c_str());
  }
  if (Status s = CheckAllCamerasSolved(*result); !s.ok()) return Fail(kCommand, s.message());
  if (world != nullptr) {
    int64_t misidentified = 0;
    const double centroid_rmse_px = WandCentroidRmsePx(samples, frame_sets, *world, &misidentified);
    std::printf(
        "wand centroids against their true projections: RMS %.4f px (%lld misidentified views "
        "left out); reprojection RMS / centroid RMS = %.3f\n",
        centroid_rmse_px, static_cast<long long>(misidentified),
        centroid_rmse_px > 0 ? result->report.reprojection_rms_px / centroid_rmse_px : 0.0);
    const CalibrationErrors errors = CompareCalibration(result->cameras, world->cameras(), true);
    std::printf(
        "against the simulator's truth (rigidly aligned): camera centres within %.3f mm, "
        "orientations within %.4f deg, focal lengths within %.3f %%\n",
        errors.position_error_mm_max, errors.rotation_error_deg_max,
        100.0 * errors.focal_error_fraction_max);
  }
  if (Status s = WriteCalibration(options.out_path, ToCalibration(*result, source)); !s.ok()) {
    return Fail(kCommand, s.message());
  }
  std::printf("wrote %s (world frame: the first camera until `mocap calibrate floor`)\n",
              options.out_path.c_str());
  return 0;
}

int RunCalibrateFloor(const CalibrateFloorOptions& options) {
  const char* kCommand = "floor";
  auto target = LoadBuiltinCalibrationTarget(options.target);
  if (!target.ok()) return Fail(kCommand, target.message());
  auto calibration = ReadCalibration(options.calibration_path);
  if (!calibration.ok()) return Fail(kCommand, calibration.message());

  std::vector<FrameSet2D> frame_sets;
  std::shared_ptr<const sim::SimWorld> world;
  if (!options.take_dir.empty()) {
    std::vector<std::string> names;
    auto take = ReadTake(options.take_dir, "floor", &names);
    if (!take.ok()) return Fail(kCommand, take.message());
    for (size_t i = 0; i < names.size() && i < calibration->cameras.size(); ++i) {
      if (names[i] != calibration->cameras[i].name()) {
        return Fail(kCommand, "camera " + std::to_string(i) + " of the take is '" + names[i] +
                                  "' but of " + options.calibration_path + " is '" +
                                  calibration->cameras[i].name() + "'");
      }
    }
    frame_sets = std::move(take).value();
  } else {
    StatusOr<sim::SimWorldOptions> scene =
        LiveSceneOptions("floor_frame", options.cameras, options.fps, options.seconds, options.seed,
                         options.ideal, options.sim_options);
    if (!scene.ok()) return Fail(kCommand, scene.message());
    sim::SimWorldOptions world_options = *scene;
    world_options.floor_frame = options.target;
    auto live = MakeLiveRig(options.rig_path, world_options);
    if (!live.ok()) return Fail(kCommand, live.message());
    world = live->world;
    const std::string record_dir =
        options.record_dir.empty() ? TimedDir("floor") : options.record_dir;
    if (Status s = MaskSimulatedRig(options.rig_path, world_options, record_dir, options.quiet,
                                    &live->rig);
        !s.ok()) {
      return Fail(kCommand, s.message());
    }
    auto take =
        world != nullptr
            ? RecordSimTake(world, live->rig, record_dir, "floor", !options.quiet, {}, {})
            : RecordRigTake(live->rig, record_dir, "floor", options.seconds, !options.quiet);
    if (!take.ok()) return Fail(kCommand, take.message());
    frame_sets = std::move(take->frame_sets);
  }

  auto floor =
      SolveFloorTake(frame_sets, calibration->cameras, *target, triangulation::FloorOptions{});
  if (!floor.ok()) return Fail(kCommand, floor.message());
  triangulation::ApplyFloor(floor->new_world_from_old, &calibration->cameras);
  calibration->info["world_frame"] = "floor frame '" + target->name + "'";
  calibration->quality["floor_fit_rms_mm"] = floor->fit_rms_mm;
  calibration->quality["floor_frames_used"] = floor->frames_used;
  std::printf("floor: '%s' found in %d frames, fit RMS %.3f mm\n", target->name.c_str(),
              floor->frames_used, floor->fit_rms_mm);
  if (world != nullptr) {
    // The world is now the floor frame where the simulated crew laid it.
    const CalibrationErrors errors =
        CompareCalibration(calibration->cameras, world->CamerasInFloorFrame(), false);
    std::printf(
        "against the simulator's truth (floor frame): camera centres within %.3f mm, "
        "orientations within %.4f deg\n",
        errors.position_error_mm_max, errors.rotation_error_deg_max);
  }
  const std::string out = options.out_path.empty() ? options.calibration_path : options.out_path;
  if (Status s = WriteCalibration(out, *calibration); !s.ok()) return Fail(kCommand, s.message());
  std::printf("wrote %s\n", out.c_str());
  return 0;
}

int RunCalibrateIntrinsics(const CalibrateIntrinsicsOptions& options) {
  const char* kCommand = "intrinsics";
  triangulation::ChessboardOptions board;
  int cols = 0, rows = 0;
  char extra = 0;
  if (std::sscanf(options.board.c_str(), "%dx%d%c", &cols, &rows, &extra) != 2) {
    return Fail(kCommand,
                "--board must be WxH (inner corners, e.g. 9x6), got '" + options.board + "'");
  }
  board.inner_cols = cols;
  board.inner_rows = rows;
  board.square_mm = options.square_mm;
  board.refine_tangential = options.tangential;
  board.refine_k3 = options.k3;
  if (Status s = board.Check(); !s.ok()) return Fail(kCommand, s.message());
  auto result = triangulation::CalibrateIntrinsicsFromFolder(options.images_dir, board);
  if (!result.ok()) return Fail(kCommand, result.message());
  for (const std::string& name : result->skipped) {
    std::fprintf(stderr, "mocap calibrate intrinsics: no board found in %s (skipped)\n",
                 name.c_str());
  }
  const Intrinsics& in = result->intrinsics;
  std::printf("board found in %d of %d images; reprojection RMS %.4f px\n", result->images_used,
              result->images_total, result->reprojection_rms_px);
  std::printf("fx %.3f  fy %.3f  cx %.3f  cy %.3f  (px)\n", in.fx, in.fy, in.cx, in.cy);
  std::printf("k1 %.6f  k2 %.6f  p1 %.6f  p2 %.6f  k3 %.6f\n", in.distortion.k1, in.distortion.k2,
              in.distortion.p1, in.distortion.p2, in.distortion.k3);
  if (!options.out_path.empty()) {
    Calibration calibration;
    calibration.cameras.emplace_back(options.name, in, Rigid3d());
    calibration.info["source"] = "chessboard " + options.board + " in " + options.images_dir;
    calibration.info["pose"] = "not calibrated (identity)";
    calibration.quality["reprojection_rms_px"] = result->reprojection_rms_px;
    if (Status s = WriteCalibration(options.out_path, calibration); !s.ok()) {
      return Fail(kCommand, s.message());
    }
    std::printf("wrote %s\n", options.out_path.c_str());
  }
  return 0;
}

}  // namespace mocap::apps
