// SPDX-License-Identifier: Apache-2.0
// `mocap demo`: the simulated rig captured end to end and compared with ground truth.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "acquisition/camera_backend.h"
#include "acquisition/loopback_namespace.h"
#include "acquisition/raw_store.h"
#include "acquisition/static_mask.h"
#include "apps/commands.h"
#include "apps/evaluation.h"
#include "apps/gige_studio.h"
#include "apps/pipeline.h"
#include "apps/studio.h"
#include "apps/take_writer.h"
#include "core/atomic_file.h"
#include "core/calibration_io.h"
#include "core/rig_config.h"
#include "firmware_sim/sim_backend.h"
#include "firmware_sim/sim_world.h"

namespace mocap::apps {

namespace {

std::string DefaultOutDir() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[64];
  std::strftime(buf, sizeof(buf), "takes/demo-%Y%m%d-%H%M%S", &tm);
  return buf;
}

// The simulated studio of the demo: the simulator's defaults or its ideal world, the user's
// single-effect overrides, then the demo's own settings. Every take of the demo (masks, wand,
// floor, capture) is of this studio.
StatusOr<sim::SimWorldOptions> DemoWorldOptions(const DemoOptions& options) {
  sim::SimWorldOptions world;
  if (Status s = ApplyStudioOptions(options.ideal, options.sim_options, &world); !s.ok()) return s;
  world.num_cameras = options.cameras;
  world.fps = options.fps;
  world.seconds = options.seconds;
  world.motion = options.motion;
  world.seed = options.seed;
  if (options.drop_probability >= 0.0) world.drop_probability = options.drop_probability;
  if (options.over_gige) {
    // What loopback carries on two cores: 1280 x 1024 cameras (a 1.3 MP machine-vision sensor)
    // with the same horizontal field of view as the default rig's 2048-pixel ones, unless
    // --sim camera_width / camera_height / focal_px say otherwise. The cameras are
    // hardware-triggered by the simulated sync unit and the sensor drops nothing: what is lost,
    // the wire and the host lose.
    const auto given = [&](const std::string& key) {
      return std::any_of(options.sim_options.begin(), options.sim_options.end(),
                         [&](const std::string& kv) { return kv.rfind(key + "=", 0) == 0; });
    };
    if (!given("focal_px")) world.rig.focal_px *= 1280.0 / world.rig.width;
    if (!given("camera_width")) world.rig.width = 1280;
    if (!given("camera_height")) world.rig.height = 1024;
    world.drop_probability = 0.0;
  }
  if (Status s = world.Check(); !s.ok()) return s;
  return world;
}

int Fail(const std::string& message) {
  std::fprintf(stderr, "mocap demo: %s\n", message.c_str());
  return 1;
}

// Seconds of the floor take: the L-frame is static, so a second of frames is plenty.
constexpr double kFloorSeconds = 1.0;

// A calibration take of the simulated rig (the same cameras, strays and seed as the demo's
// take): `scene` is "wand_wave" or "floor_frame".
StatusOr<RecordedTake> RecordCalibrationTake(
    const DemoOptions& options, const RigConfig& rig, const std::string& scene, double seconds,
    const std::string& take_dir, const std::string& kind,
    const std::function<std::string()>& progress_detail,
    const std::function<void(const FrameSet2D&)>& on_frame_set,
    std::shared_ptr<const sim::SimWorld>* world_out = nullptr) {
  StatusOr<sim::SimWorldOptions> studio = DemoWorldOptions(options);
  if (!studio.ok()) return studio.status();
  sim::SimWorldOptions world_options = *studio;
  world_options.scene = scene;
  world_options.wand = options.wand;
  world_options.seconds = seconds;
  if (Status s = world_options.Check(); !s.ok()) return s;
  auto world = sim::SimWorld::Create(world_options);
  if (!world.ok()) return world.status();
  const std::shared_ptr<const sim::SimWorld> shared(std::move(world).value());
  if (world_out != nullptr) *world_out = shared;
  return RecordSimTake(shared, rig, take_dir, kind, !options.quiet, progress_detail, on_frame_set);
}

// The studio's calibration: wand wave -> lenses and poses from nominal values -> L-frame ->
// world frame. Fills the calibration part of report.json.
StatusOr<Calibration> CalibrateSimRig(const DemoOptions& options, const RigConfig& rig,
                                      const std::string& out_dir, nlohmann::json* report) {
  std::shared_ptr<const sim::SimWorld> wave_world;
  auto wand = LoadBuiltinCalibrationTarget(options.wand);
  if (!wand.ok()) return wand.status();
  const triangulation::WandDetector detector(*wand, triangulation::WandDetectOptions{});
  triangulation::WandCoverage coverage(CameraNames(rig), NominalIntrinsics(rig), 6, 4);
  if (!options.quiet) {
    std::fprintf(stderr, "mocap demo: wand wave, %.0f s with '%s'\n", options.wand_seconds,
                 wand->name.c_str());
  }
  auto wave = RecordCalibrationTake(
      options, rig, "wand_wave", options.wand_seconds, out_dir + "/wand", "wand",
      [&coverage] { return coverage.Line(); },
      [&](const FrameSet2D& set) { coverage.Add(detector.FromFrameSet(set)); }, &wave_world);
  if (!wave.ok()) return wave.status();
  const std::vector<triangulation::WandSample> samples = FindWand(wave->frame_sets, detector);
  triangulation::WandCalibrationOptions solve_options;
  solve_options.max_frames = options.wand_max_frames;
  const bool quiet = options.quiet;
  auto solved =
      triangulation::CalibrateFromWand(samples, *wand, CameraNames(rig), NominalIntrinsics(rig),
                                       solve_options, [quiet](const std::string& line) {
                                         if (!quiet) std::fprintf(stderr, "  %s\n", line.c_str());
                                       });
  if (!solved.ok()) return Status::Error("wand calibration: " + solved.message());
  if (!options.quiet) std::fprintf(stderr, "%s", solved->report.Table().c_str());
  for (const std::string& warning : solved->report.warnings) {
    std::fprintf(stderr, "mocap demo: calibration warning: %s\n", warning.c_str());
  }
  if (Status s = CheckAllCamerasSolved(*solved); !s.ok()) return s;

  auto floor_target = LoadBuiltinCalibrationTarget("lframe4");
  if (!floor_target.ok()) return floor_target.status();
  if (!options.quiet) std::fprintf(stderr, "mocap demo: L-frame on the floor\n");
  auto floor_take = RecordCalibrationTake(options, rig, "floor_frame", kFloorSeconds,
                                          out_dir + "/floor", "floor", {}, {});
  if (!floor_take.ok()) return floor_take.status();
  std::vector<CameraModel> cameras = solved->cameras;
  auto floor =
      SolveFloorTake(floor_take->frame_sets, cameras, *floor_target, triangulation::FloorOptions{});
  if (!floor.ok()) return Status::Error("floor calibration: " + floor.message());
  triangulation::ApplyFloor(floor->new_world_from_old, &cameras);

  const triangulation::WandCalibrationReport& quality = solved->report;
  (*report)["source"] = "wand wave + L-frame";
  (*report)["reprojection_rms_px"] = quality.reprojection_rms_px;
  int64_t misidentified = 0;
  const double centroid_rmse_px =
      WandCentroidRmsePx(samples, wave->frame_sets, *wave_world, &misidentified);
  (*report)["wand_centroid_rmse_px"] = centroid_rmse_px;
  (*report)["wand_views_misidentified"] = misidentified;
  (*report)["reprojection_over_centroid_rms"] =
      centroid_rmse_px > 0 ? quality.reprojection_rms_px / centroid_rmse_px : 0.0;
  (*report)["wand_length_error_mm_mean"] = quality.wand_length_error_mm_mean;
  (*report)["wand_length_error_mm_std"] = quality.wand_length_error_mm_std;
  (*report)["solve_seconds"] = quality.solve_seconds;
  (*report)["wand_frames"] = static_cast<int64_t>(wave->frame_sets.size());
  (*report)["wand_frames_identified"] = static_cast<int64_t>(samples.size());
  (*report)["wand_frames_used"] = quality.frames_used;
  (*report)["rating"] = quality.rig_rating;
  (*report)["warnings"] = quality.warnings;
  (*report)["floor_fit_rms_mm"] = floor->fit_rms_mm;
  (*report)["floor_frames_used"] = floor->frames_used;

  Calibration calibration;
  calibration.cameras = std::move(cameras);
  calibration.info["source"] = "wand wave (" + wand->name + ") + floor frame (lframe4)";
  calibration.info["world_frame"] = "floor frame 'lframe4'";
  calibration.info["rating"] = quality.rig_rating;
  calibration.quality["reprojection_rms_px"] = quality.reprojection_rms_px;
  calibration.quality["wand_length_error_mm_mean"] = quality.wand_length_error_mm_mean;
  calibration.quality["wand_length_error_mm_std"] = quality.wand_length_error_mm_std;
  calibration.quality["floor_fit_rms_mm"] = floor->fit_rms_mm;
  return calibration;
}

}  // namespace

int RunDemo(const DemoOptions& options) {
  if (options.over_gige) {
    // Before any thread starts: a network of this process's own with only loopback, where the
    // simulated cameras are served and Aravis's discovery stays on this machine.
    if (Status s = acquisition::EnterLoopbackNamespace(options.cameras + 1); !s.ok()) {
      return Fail("--over-gige: " + s.message());
    }
  }
  SetStudioOverGige(options.over_gige);
  const auto wall_start = std::chrono::steady_clock::now();
  StatusOr<sim::SimWorldOptions> studio = DemoWorldOptions(options);
  if (!studio.ok()) return Fail(studio.message());
  const sim::SimWorldOptions world_options = *studio;

  // One world: the `sim` backend renders from it, the report takes its ground truth.
  auto created = sim::SimWorld::Create(world_options);
  if (!created.ok()) return Fail(created.message());
  const std::shared_ptr<const sim::SimWorld> world = std::move(created).value();

  const std::string out_dir = options.out_dir.empty() ? DefaultOutDir() : options.out_dir;
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return Fail("cannot create output folder '" + out_dir + "': " + ec.message());

  // rig.toml as a studio writes it before calibrating: names, image sizes, nominal lenses.
  RigConfig rig = MakeSimRigConfig(*world, 0.05);
  const std::vector<std::string> names = CameraNames(rig);

  // Studio workflow, step 1: learn each camera's static-reflection mask from the empty volume
  // and store the masks with the rig (masks/cam_<i>.pgm beside rig.toml; 8-bit PGM, 255 =
  // masked). Every later take captures with the masks read back from there.
  PipelineOptions pipeline;
  pipeline.capture.detector.split_merged = options.split_merged;
  if (options.refine == "flagged") {
    pipeline.capture.detector.refine = acquisition::CentroidRefinement::kFlagged;
  } else if (options.refine == "all") {
    pipeline.capture.detector.refine = acquisition::CentroidRefinement::kAll;
  } else if (options.refine != "none") {
    return Fail("--refine must be none, flagged or all, got '" + options.refine + "'");
  }
  nlohmann::json mask_files = nlohmann::json::array();
  if (options.learn_masks) {
    auto learned = LearnSimMasks(world_options, out_dir, pipeline.capture.detector, &rig);
    if (!learned.ok()) return Fail(learned.message());
    for (const std::string& name : *learned) mask_files.push_back(name);
  }
  const std::string rig_path = out_dir + "/rig.toml";
  if (Status s = WriteRigConfig(rig_path, rig); !s.ok()) return Fail(s.message());
  auto rig_read = ReadRigConfig(rig_path);
  if (!rig_read.ok()) return Fail(rig_read.message());
  rig = std::move(rig_read).value();
  auto masks = LoadRigMasks(rig);
  if (!masks.ok()) return Fail(masks.message());
  double masked_pixels_fraction = 0.0;
  for (const auto& mask : *masks) {
    masked_pixels_fraction += mask.MaskedFraction() / static_cast<double>(masks->size());
  }
  pipeline.capture.masks = std::move(masks).value();

  // Steps 2 and 3: wave the wand, solve the rig, lay the L-frame (or, with --true-calibration,
  // take the simulator's calibration).
  Calibration calibration;
  nlohmann::json calibration_report;
  if (options.calibrate) {
    auto solved = CalibrateSimRig(options, rig, out_dir, &calibration_report);
    if (!solved.ok()) return Fail(solved.message());
    calibration = std::move(solved).value();
    // The calibration's world is the floor frame where the simulated crew laid it.
    const CalibrationErrors errors =
        CompareCalibration(calibration.cameras, world->CamerasInFloorFrame(), false);
    calibration_report["camera_position_error_mm_max"] = errors.position_error_mm_max;
    calibration_report["camera_rotation_error_deg_max"] = errors.rotation_error_deg_max;
    calibration_report["focal_error_fraction_max"] = errors.focal_error_fraction_max;
  } else {
    calibration.cameras = world->cameras();
    calibration.info["source"] = "firmware_sim ground truth";
    // The simulator's world stands on its floor (z = 0, Z up), as a floor calibration's does.
    calibration.info[std::string(kWorldFrameKey)] = "floor frame (the simulator's floor, z = 0)";
    calibration_report["source"] = "firmware_sim ground truth";
  }
  const std::string calibration_path = out_dir + "/calibration.toml";
  if (Status s = WriteCalibration(calibration_path, calibration); !s.ok()) return Fail(s.message());
  auto read_back = ReadCalibration(calibration_path);
  if (!read_back.ok()) return Fail(read_back.message());
  // The reconstruction's gates from the calibration's measured noise, the separation and reach
  // from the marker set's markers, the volume from the cameras and the floor.
  ConfigureReconstruction(*read_back, world->marker_set().marker_diameter_mm, &rig, &pipeline);

  auto made = MakeStudioBackend(world);
  if (!made.ok()) return Fail(made.message());
  const std::unique_ptr<acquisition::CameraBackend> backend = std::move(made).value();

  if (!options.quiet) {
    std::fprintf(stderr,
                 "mocap demo: %d simulated cameras at %.0f Hz, %.1f s of '%s' (%lld frames), "
                 "performer wears %zu markers\n",
                 options.cameras, options.fps, options.seconds, options.motion.c_str(),
                 static_cast<long long>(world->num_frames()), world->marker_set().markers.size());
  }

  pipeline.capture.fps = options.fps;
  pipeline.capture.camera.fps = options.fps;
  pipeline.capture.camera.lossless = true;  // Simulation runs faster than real time.
  pipeline.expected_frames = world->num_frames();
  pipeline.progress = !options.quiet;

  EvaluationOptions evaluation;
  evaluation.phantom_distance_mm = world->marker_set().marker_diameter_mm;
  Evaluator evaluator(evaluation);
  std::vector<CameraTruth> truth(world->cameras().size());
  std::vector<sim::SimWorld::MarkerView> views;
  sim::PerformerState state, exposure;
  const Rigid3d truth_from_sim = options.calibrate ? world->FloorFrameFromWorld() : Rigid3d();
  const auto on_frame_set = [&](const FrameSet2D& set2d, const FrameSet3D& set3d) {
    // Each camera's frame id counts its own exposures; the truth of its image is that exposure's
    // (the markers at the middle of their paths over it), and the 3D truth of the set the mean
    // over its cameras' exposures (in free run they differ by up to a frame period: that is the
    // rig's error, not the truth's).
    int present = 0;
    for (size_t c = 0; c < truth.size() && c < set2d.cameras.size(); ++c) {
      const CameraCentroids& camera = set2d.cameras[c];
      if (!camera.present) continue;
      world->FillExposureState(static_cast<int>(c), camera.frame_id, &exposure);
      if (present == 0) {
        state.markers_world_mm = exposure.markers_world_mm;
      } else {
        for (size_t m = 0; m < state.markers_world_mm.size(); ++m) {
          state.markers_world_mm[m] += exposure.markers_world_mm[m];
        }
      }
      ++present;
      world->Truth(static_cast<int>(c), camera.frame_id, &views);
      truth[c].visible.resize(views.size());
      truth[c].pixels.resize(views.size());
      truth[c].visible_fraction.resize(views.size());
      truth[c].worn.resize(views.size());
      for (size_t i = 0; i < views.size(); ++i) {
        truth[c].visible[i] = views[i].visible ? 1 : 0;
        truth[c].pixels[i] = views[i].pixel;
        truth[c].visible_fraction[i] = static_cast<float>(views[i].visible_fraction);
        truth[c].worn[i] = world->IsWorn(static_cast<int>(i)) ? 1 : 0;
      }
    }
    if (present == 0) return;
    // The truth in the calibration's world (the floor frame, when calibrated on it).
    for (Eigen::Vector3d& marker : state.markers_world_mm) {
      marker = truth_from_sim * (marker / present);
    }
    evaluator.Add(set2d, set3d, state.markers_world_mm, truth);
  };
  // The capture take's raw store: every 2D frame set, so the take can be re-processed.
  acquisition::RawStoreInfo store_info;
  store_info.kind = "capture";
  store_info.rate_hz = options.fps;
  store_info.camera_names = names;
  auto store = acquisition::RawStoreWriter::Create(out_dir + "/raw.sqlite", store_info);
  if (!store.ok()) return Fail(store.message());
  Status store_status;
  auto result = RunPipeline(*backend, read_back->cameras, pipeline,
                            [&](const FrameSet2D& set2d, const FrameSet3D& set3d) {
                              if (store_status.ok()) store_status = (*store)->Append(set2d);
                              // The 3D points with every contributing camera (the C3D's 7
                              // camera bits fold them).
                              if (store_status.ok()) store_status = (*store)->AppendPoints(set3d);
                              on_frame_set(set2d, set3d);
                            });
  if (Status s = (*store)->Close(); store_status.ok()) store_status = s;
  if (!store_status.ok()) return Fail(store_status.message());
  if (!result.ok()) return Fail(result.message());

  if (const std::string error = FirstCameraError(*result); !error.empty()) {
    return Fail("simulated " + error);
  }
  const std::string c3d_path = out_dir + "/markers.c3d";
  if (Status s = WriteTrajectoriesC3d(c3d_path, result->trajectories, result->frame_sets,
                                      options.fps, TrajectoryC3dOptions{.camera_names = names});
      !s.ok()) {
    return Fail(s.message());
  }
  const double wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  nlohmann::json report;
  report["frames"] = result->frame_sets;
  report["cameras"] = options.cameras;
  report["fps"] = options.fps;
  report["seconds"] = options.seconds;
  report["motion"] = options.motion;
  report["seed"] = options.seed;
  report["truth"]["markers"] = world->marker_set().markers.size();
  report["truth"]["marker_set"] = world->marker_set().name;
  report["truth"]["marker_samples_seen_by_two_or_more"] = evaluator.truth_seen_by_two();
  report["reconstruction"]["reconstructed_fraction"] = evaluator.reconstructed_fraction();
  report["reconstruction"]["rmse_mm"] = evaluator.rmse_mm();
  report["reconstruction"]["ghost_fraction"] = evaluator.ghost_fraction();
  report["reconstruction"]["points"] = evaluator.points();
  report["reconstruction"]["ghosts"] = evaluator.ghosts();
  report["reconstruction"]["phantom_fraction"] = evaluator.phantom_fraction();
  report["reconstruction"]["phantoms"] = evaluator.phantoms();
  report["reconstruction"]["points_per_frame"] =
      result->frame_sets > 0
          ? static_cast<double>(result->points) / static_cast<double>(result->frame_sets)
          : 0.0;
  report["reconstruction"]["trajectories"] = result->trajectories.size();
  report["reconstruction"]["seconds"] = result->reconstruct_seconds;
  report["reconstruction"]["gates"] = result->gates;
  report["reconstruction"]["rejected_outside_volume"] =
      result->reconstructor.rejected_outside_volume;
  report["detection"]["centroid_rmse_px"] = evaluator.centroid_rmse_px();
  report["detection"]["detected_fraction"] = evaluator.centroid_detected_fraction();
  report["detection"]["merged_fraction"] = evaluator.merged_fraction();
  for (const auto& [name, cls] : {std::pair<const char*, const Evaluator::CentroidClass*>{
                                      "whole_new", &evaluator.whole_new()},
                                  {"worn", &evaluator.worn()},
                                  {"partly_hidden", &evaluator.partly_hidden()}}) {
    report["detection"]["centroids"][name] = {{"views", cls->views},
                                              {"detected_fraction", cls->detected_fraction()},
                                              {"rmse_px", cls->rmse_px()}};
  }
  // Counted on the centroids after the mask: what the reconstruction really had to reject.
  report["detection"]["unmatched_centroids"] = evaluator.stray_centroids();
  report["detection"]["masked_pixels_fraction"] = masked_pixels_fraction;
  report["detection"]["masked_frames_per_camera"] = kEmptyVolumeFrames;
  int64_t masked_centroids = 0;
  for (const auto& c : result->cameras) masked_centroids += c.masked_centroids;
  report["detection"]["masked_centroids"] = masked_centroids;
  double detect_seconds = 0.0;
  int64_t frames_detected = 0;
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& c : result->cameras) {
    detect_seconds += c.detect_seconds;
    frames_detected += c.frames_detected;
    cameras.push_back(
        {{"name", c.name},
         {"frames", c.frames_detected},
         {"centroids_per_frame", c.frames_detected > 0 ? static_cast<double>(c.centroids) /
                                                             static_cast<double>(c.frames_detected)
                                                       : 0.0},
         {"masked_centroids", c.masked_centroids},
         {"dropped_by_device", c.camera.dropped_by_device},
         {"dropped_by_queue", c.camera.dropped_by_queue},
         // Stream health (network cameras; 0 for the in-process simulator): frames completed,
         // frames with missing packets (never delivered), packets resent and missing, buffer
         // underruns, and frames lost in all (gaps in the frame ids, which include the
         // incomplete ones; the queue; while away).
         {"completed", c.camera.delivered},
         {"incomplete", c.camera.incomplete},
         {"resent_packets", c.camera.resent_packets},
         {"missing_packets", c.camera.missing_packets},
         {"underruns", c.camera.underruns},
         {"disconnects", c.camera.disconnects},
         {"lost", c.camera.dropped_by_device + c.camera.dropped_by_queue +
                      c.camera.lost_while_disconnected},
         // What the camera took of its settings, read back (network cameras), and where that
         // differs from what was asked.
         {"settings", c.applied_settings},
         {"settings_warnings", c.configuration_warnings},
         {"error", c.error}});
  }
  report["detection"]["ms_per_frame"] =
      frames_detected > 0 ? 1e3 * detect_seconds / static_cast<double>(frames_detected) : 0.0;
  report["acquisition"]["cameras"] = cameras;
  report["acquisition"]["frame_sets"] = result->frame_sets;
  report["acquisition"]["incomplete_frame_sets"] = result->incomplete_frame_sets;
  // How far apart the cameras stamped one instant (device clocks; host receive times for
  // free-running network cameras): mean and largest over the sets.
  report["acquisition"]["set_spread_us"] = {{"mean", result->set_spread_mean_us},
                                            {"max", result->set_spread_max_us}};
  int64_t late_frames = 0, missing_frames = 0;
  for (const auto& c : result->assembler.cameras) {
    late_frames += c.late;
    missing_frames += c.missing;
  }
  report["acquisition"]["late_frames"] = late_frames;
  report["acquisition"]["missing_frames"] = missing_frames;
  report["acquisition"]["period_ns"] = result->assembler.period_ns;
  report["calibration"] = calibration_report;
  report["wall_seconds"] = wall_seconds;
  report["files"] = {{"c3d", "markers.c3d"},
                     {"calibration", "calibration.toml"},
                     {"rig", "rig.toml"},
                     {"raw_store", "raw.sqlite"},
                     {"masks", mask_files}};
  if (options.calibrate) {
    report["files"]["wand_take"] = "wand/raw.sqlite";
    report["files"]["floor_take"] = "floor/raw.sqlite";
  }
  const std::string report_path = out_dir + "/report.json";
  if (Status s = WriteFileAtomically(report_path, report.dump(2) + "\n"); !s.ok()) {
    return Fail(s.message());
  }

  std::printf("frames %lld, cameras %d, %.0f Hz, %zu true markers\n",
              static_cast<long long>(result->frame_sets), options.cameras, options.fps,
              world->marker_set().markers.size());
  std::printf("reconstructed fraction %.4f   rmse %.3f mm   ghost fraction %.4f (phantoms %.4f)\n",
              evaluator.reconstructed_fraction(), evaluator.rmse_mm(), evaluator.ghost_fraction(),
              evaluator.phantom_fraction());
  std::printf("centroid rmse %.4f px   detected %.4f of isolated markers (%.3f touch another)\n",
              evaluator.centroid_rmse_px(), evaluator.centroid_detected_fraction(),
              evaluator.merged_fraction());
  std::printf("  whole and new %.4f px, worn %.4f px, partly hidden %.4f px (%.3f of the views)\n",
              evaluator.whole_new().rmse_px(), evaluator.worn().rmse_px(),
              evaluator.partly_hidden().rmse_px(),
              static_cast<double>(evaluator.partly_hidden().views) /
                  std::max<double>(1.0, static_cast<double>(evaluator.whole_new().views +
                                                            evaluator.worn().views +
                                                            evaluator.partly_hidden().views)));
  if (options.calibrate) {
    std::printf(
        "calibration: reprojection %.4f px   wand length %+.4f mm (std %.4f)   camera centres "
        "within %.3f mm, orientations within %.4f deg of truth   solved in %.1f s\n",
        calibration_report["reprojection_rms_px"].get<double>(),
        calibration_report["wand_length_error_mm_mean"].get<double>(),
        calibration_report["wand_length_error_mm_std"].get<double>(),
        calibration_report["camera_position_error_mm_max"].get<double>(),
        calibration_report["camera_rotation_error_deg_max"].get<double>(),
        calibration_report["solve_seconds"].get<double>());
  }
  std::printf("wall %.1f s; wrote %s, %s, %s\n", wall_seconds, c3d_path.c_str(),
              report_path.c_str(), calibration_path.c_str());
  return 0;
}

}  // namespace mocap::apps
