// SPDX-License-Identifier: Apache-2.0
// The studio workflow steps: rig of the simulator, recording takes, wand and floor solves,
// calibration against truth.
#include "apps/studio.h"

#include "firmware_sim/sim_options.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <Eigen/Geometry>

#include "acquisition/aravis_backend.h"
#include "acquisition/raw_store.h"
#include "acquisition/static_mask.h"
#include "apps/gige_studio.h"
#include "firmware_sim/sim_backend.h"

namespace mocap::apps {

RigConfig MakeSimRigConfig(const sim::SimWorld& world, double focal_error_fraction) {
  RigConfig rig;
  rig.name = "firmware_sim ring";
  rig.rate_hz = world.fps();
  rig.sync = SyncMode::kTrigger;
  rig.discovery_interfaces = {"lo"};
  const double nominal_focal_px = world.options().rig.focal_px * (1.0 + focal_error_fraction);
  for (int i = 0; i < world.num_cameras(); ++i) {
    const CameraModel& camera = world.cameras()[static_cast<size_t>(i)];
    RigCameraConfig config;
    config.name = camera.name();
    config.backend = "sim";
    config.id = std::to_string(i);
    config.width = camera.intrinsics().width;
    config.height = camera.intrinsics().height;
    config.focal_px = nominal_focal_px;
    rig.cameras.push_back(config);
  }
  return rig;
}

std::vector<std::string> CameraNames(const RigConfig& rig) {
  std::vector<std::string> names;
  for (const RigCameraConfig& camera : rig.cameras) names.push_back(camera.name);
  return names;
}

std::vector<std::pair<int, int>> CameraSizes(const RigConfig& rig) {
  std::vector<std::pair<int, int>> sizes;
  for (const RigCameraConfig& camera : rig.cameras) sizes.emplace_back(camera.width, camera.height);
  return sizes;
}

std::vector<Intrinsics> NominalIntrinsics(const RigConfig& rig) {
  std::vector<Intrinsics> nominal;
  for (const RigCameraConfig& camera : rig.cameras) nominal.push_back(camera.NominalIntrinsics());
  return nominal;
}

StatusOr<std::vector<acquisition::StaticMask>> LoadRigMasks(const RigConfig& rig) {
  std::vector<acquisition::StaticMask> masks(rig.cameras.size());
  bool any = false;
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    const std::string path = rig.MaskPath(static_cast<int>(i));
    if (path.empty()) continue;
    auto mask = acquisition::StaticMask::Load(path);
    if (!mask.ok()) {
      return Status::Error("rig camera '" + rig.cameras[i].name + "': " + mask.message());
    }
    masks[i] = std::move(mask).value();
    any = true;
  }
  if (!any) masks.clear();
  return masks;
}

StatusOr<RecordedTake> RecordTake(acquisition::CameraBackend& backend, const RigConfig& rig,
                                  const std::string& take_dir, const std::string& kind,
                                  CaptureRunOptions options,
                                  const std::function<void(const FrameSet2D&)>& on_frame_set) {
  std::error_code ec;
  std::filesystem::create_directories(take_dir, ec);
  if (ec) return Status::Error("cannot create take folder '" + take_dir + "': " + ec.message());
  RigConfig rig_copy = rig;
  // The copy beside the take keeps the masks it names reachable from the take folder.
  for (size_t i = 0; i < rig_copy.cameras.size(); ++i) {
    const std::string mask = rig.MaskPath(static_cast<int>(i));
    if (!mask.empty()) rig_copy.cameras[i].mask = std::filesystem::absolute(mask).string();
  }
  if (Status s = WriteRigConfig(take_dir + "/rig.toml", rig_copy); !s.ok()) return s;

  acquisition::RawStoreInfo info;
  info.kind = kind;
  info.rate_hz = rig.rate_hz;
  info.camera_names = CameraNames(rig);
  auto store = acquisition::RawStoreWriter::Create(take_dir + "/raw.sqlite", info);
  if (!store.ok()) return store.status();

  RecordedTake take;
  take.raw_store_path = (*store)->path();
  Status store_status;
  auto run =
      RunCapture(backend, info.camera_names, CameraSizes(rig), options, [&](const FrameSet2D& set) {
        // A full disk stops the recording, not the capture: the frame sets
        // stay in memory and the error is reported at the end.
        if (store_status.ok()) store_status = (*store)->Append(set);
        take.frame_sets.push_back(set);
        if (on_frame_set) on_frame_set(set);
      });
  const Status closed = (*store)->Close();
  if (!run.ok()) return run.status();
  if (!store_status.ok()) return store_status;
  if (!closed.ok()) return closed;
  take.capture = std::move(run).value();
  return take;
}

namespace {

// Learns the static-reflection mask of every camera named from the empty volume of the rig.
StatusOr<std::vector<acquisition::StaticMask>> LearnEmptyVolumeMasks(
    const sim::SimWorldOptions& take_options, const std::vector<std::string>& camera_names,
    const acquisition::StaticMaskOptions& mask_options) {
  sim::SimWorldOptions empty = take_options;
  empty.scene = sim::kScenePerformer;
  empty.empty_volume = true;
  empty.drop_probability = 0.0;
  empty.seconds = (kEmptyVolumeFrames + 0.5) / take_options.fps;
  auto world = sim::SimWorld::Create(empty);
  if (!world.ok()) return world.status();
  auto made = MakeStudioBackend(std::shared_ptr<const sim::SimWorld>(std::move(world).value()));
  if (!made.ok()) return made.status();
  const std::unique_ptr<acquisition::CameraBackend> backend = std::move(made).value();
  const std::vector<acquisition::CameraInfo> listed = backend->ListCameras();
  acquisition::CameraSettings settings;
  settings.fps = take_options.fps;
  settings.lossless = true;
  std::vector<acquisition::StaticMask> masks;
  for (const std::string& camera_name : camera_names) {
    std::string id;
    for (const auto& info : listed) {
      if (info.name == camera_name) id = info.id;
    }
    if (id.empty()) return Status::Error("empty volume: no camera named '" + camera_name + "'");
    auto camera = backend->OpenCamera(id);
    if (!camera.ok()) return camera.status();
    if (Status s = (*camera)->Configure(settings); !s.ok()) return s;
    if (Status s = (*camera)->Start(); !s.ok()) return s;
    acquisition::StaticMaskLearner learner(mask_options);
    Frame frame;
    for (;;) {
      const acquisition::WaitResult result = (*camera)->WaitFrame(1'000'000'000, &frame);
      if (result == acquisition::WaitResult::kEndOfStream) break;
      if (result != acquisition::WaitResult::kFrame) {
        (*camera)->Stop();
        return Status::Error("empty volume: camera '" + camera_name +
                             "': " + (*camera)->last_error());
      }
      const Status added = learner.Add(frame.image);
      (*camera)->ReleaseFrame(frame);
      if (!added.ok()) {
        (*camera)->Stop();
        return Status::Error("empty volume: camera '" + camera_name + "': " + added.message());
      }
    }
    (*camera)->Stop();
    masks.push_back(learner.Finish());
  }
  return masks;
}

}  // namespace

StatusOr<std::vector<std::string>> LearnSimMasks(const sim::SimWorldOptions& world_options,
                                                 const std::string& folder,
                                                 const acquisition::DetectorOptions& detector,
                                                 RigConfig* rig) {
  acquisition::StaticMaskOptions mask_options;
  mask_options.threshold = detector.threshold;
  mask_options.mono16_bits = detector.mono16_bits;
  auto learned = LearnEmptyVolumeMasks(world_options, CameraNames(*rig), mask_options);
  if (!learned.ok()) return learned.status();
  std::error_code ec;
  std::filesystem::create_directories(folder + "/masks", ec);
  if (ec) return Status::Error("cannot create folder '" + folder + "/masks': " + ec.message());
  std::vector<std::string> names;
  for (size_t i = 0; i < learned->size(); ++i) {
    const std::string name = "masks/cam_" + std::to_string(i) + ".pgm";
    if (Status s = (*learned)[i].Save(folder + "/" + name); !s.ok()) return s;
    rig->cameras[i].mask = name;
    names.push_back(name);
  }
  rig->folder = folder;
  return names;
}

Status ApplyStudioOptions(bool ideal, const std::vector<std::string>& sim_options,
                          sim::SimWorldOptions* world) {
  if (ideal) *world = world->Ideal();
  for (const std::string& pair : sim_options) {
    const size_t eq = pair.find('=');
    if (eq == std::string::npos || eq == 0) {
      return Status::Error("--sim '" + pair + "': expected KEY=VALUE");
    }
    if (Status s = sim::ApplySimOption(pair.substr(0, eq), pair.substr(eq + 1), world); !s.ok()) {
      return Status::Error("--sim " + pair + ": " + s.message());
    }
  }
  return Status::Ok();
}

StatusOr<RecordedTake> RecordSimTake(std::shared_ptr<const sim::SimWorld> world,
                                     const RigConfig& rig, const std::string& take_dir,
                                     const std::string& kind, bool progress,
                                     const std::function<std::string()>& progress_detail,
                                     const std::function<void(const FrameSet2D&)>& on_frame_set) {
  auto masks = LoadRigMasks(rig);
  if (!masks.ok()) return masks.status();
  auto made = MakeStudioBackend(world);
  if (!made.ok()) return made.status();
  const std::unique_ptr<acquisition::CameraBackend> backend = std::move(made).value();
  CaptureRunOptions capture;
  capture.capture.fps = rig.rate_hz;
  capture.capture.camera.fps = rig.rate_hz;
  capture.capture.camera.lossless = true;
  capture.capture.masks = std::move(masks).value();
  capture.expected_frames = world->num_frames();
  capture.progress = progress;
  capture.progress_detail = progress_detail;
  auto take = RecordTake(*backend, rig, take_dir, kind, capture, on_frame_set);
  if (!take.ok()) return take.status();
  if (const std::string error = FirstCameraError(take->capture.cameras); !error.empty()) {
    return Status::Error(kind + " take: simulated " + error);
  }
  return take;
}

namespace {

// A rig camera: its backend's camera, configured at the rig's exposure and gain for it.
class RigCamera final : public acquisition::ForwardingCamera {
 public:
  RigCamera(std::unique_ptr<acquisition::Camera> inner, const RigCameraConfig& config)
      : ForwardingCamera(std::move(inner)),
        exposure_us_(config.exposure_us),
        gain_db_(config.gain_db) {}
  Status Configure(const acquisition::CameraSettings& settings) override {
    acquisition::CameraSettings own = settings;
    own.exposure_us = exposure_us_;
    own.gain_db = gain_db_;
    return inner().Configure(own);
  }

 private:
  double exposure_us_;
  double gain_db_;
};

class RigBackend final : public acquisition::CameraBackend {
 public:
  explicit RigBackend(RigConfig rig) : rig_(std::move(rig)) {
    acquisition::RegisterBuiltinBackends(registry_);
  }
  std::string name() const override { return "rig.toml"; }
  std::vector<acquisition::CameraInfo> ListCameras() override {
    std::vector<acquisition::CameraInfo> cameras;
    for (const RigCameraConfig& camera : rig_.cameras) {
      acquisition::CameraInfo info;
      info.id = camera.name;
      info.name = camera.name;
      info.width = camera.width;
      info.height = camera.height;
      cameras.push_back(std::move(info));
    }
    return cameras;
  }
  StatusOr<std::unique_ptr<acquisition::Camera>> OpenCamera(const std::string& name) override {
    const int index = rig_.IndexOf(name);
    if (index < 0) return Status::Error("rig.toml has no camera '" + name + "'");
    const RigCameraConfig& camera = rig_.cameras[static_cast<size_t>(index)];
    auto& backend = backends_[camera.backend];
    if (backend == nullptr) {
      auto created = registry_.Create(camera.backend, {});
      if (!created.ok()) return Status::Error("camera '" + name + "': " + created.message());
      backend = std::move(created).value();
    }
    acquisition::BackendOptions settings(camera.settings.begin(), camera.settings.end());
    if (camera.backend == acquisition::kAravisBackendName && settings.count("sync") == 0) {
      settings["sync"] = SyncModeName(rig_.sync);
    }
    auto opened = backend->OpenConfiguredCamera(camera.id, settings);
    if (!opened.ok()) return Status::Error("camera '" + name + "': " + opened.message());
    return std::unique_ptr<acquisition::Camera>(
        std::make_unique<RigCamera>(std::move(opened).value(), camera));
  }

 private:
  RigConfig rig_;
  acquisition::BackendRegistry registry_;
  std::map<std::string, std::unique_ptr<acquisition::CameraBackend>> backends_;
};

}  // namespace

std::unique_ptr<acquisition::CameraBackend> MakeRigBackend(const RigConfig& rig) {
  return std::make_unique<RigBackend>(rig);
}

StatusOr<RecordedTake> RecordRigTake(const RigConfig& rig, const std::string& take_dir,
                                     const std::string& kind, double seconds, bool progress,
                                     const std::function<std::string()>& progress_detail,
                                     const std::function<void(const FrameSet2D&)>& on_frame_set) {
  auto masks = LoadRigMasks(rig);
  if (!masks.ok()) return masks.status();
  const std::unique_ptr<acquisition::CameraBackend> backend = MakeRigBackend(rig);
  CaptureRunOptions capture;
  capture.capture.fps = rig.rate_hz;
  capture.capture.camera.fps = rig.rate_hz;
  capture.capture.masks = std::move(masks).value();
  capture.expected_frames = std::llround(seconds * rig.rate_hz);
  capture.max_frame_sets = capture.expected_frames;
  capture.progress = progress;
  capture.progress_detail = progress_detail;
  auto take = RecordTake(*backend, rig, take_dir, kind, capture, on_frame_set);
  if (!take.ok()) return take.status();
  if (const std::string error = FirstCameraError(take->capture.cameras); !error.empty()) {
    return Status::Error(kind + " take: " + error);
  }
  return take;
}

StatusOr<std::vector<FrameSet2D>> ReadTake(const std::string& take_dir, const std::string& kind,
                                           std::vector<std::string>* camera_names) {
  const std::string path = take_dir + "/raw.sqlite";
  auto reader = acquisition::RawStoreReader::Open(path);
  if (!reader.ok()) return reader.status();
  if (!kind.empty() && (*reader)->info().kind != kind) {
    return Status::Error(path + ": is a '" + (*reader)->info().kind + "' take, not a '" + kind +
                         "' take");
  }
  if (camera_names != nullptr) *camera_names = (*reader)->info().camera_names;
  return (*reader)->ReadAll();
}

std::vector<triangulation::WandSample> FindWand(const std::vector<FrameSet2D>& frame_sets,
                                                const triangulation::WandDetector& detector) {
  std::vector<triangulation::WandSample> samples;
  for (const FrameSet2D& set : frame_sets) {
    triangulation::WandSample sample = detector.FromFrameSet(set);
    if (!sample.views.empty()) samples.push_back(std::move(sample));
  }
  return samples;
}

Status CheckAllCamerasSolved(const triangulation::WandCalibrationResult& result) {
  std::string unsolved;
  for (const triangulation::CameraCalibrationQuality& camera : result.report.cameras) {
    if (camera.solved) continue;
    unsolved += (unsolved.empty() ? "" : "; ") + camera.name + " (" + std::to_string(camera.views) +
                " wand views" + (camera.advice.empty() ? "" : ": " + camera.advice) + ")";
  }
  if (unsolved.empty()) return Status::Ok();
  return Status::Error("the wand wave did not calibrate every camera: " + unsolved +
                       "; wave the wand where these cameras see it and run again");
}

StatusOr<triangulation::FloorResult> SolveFloorTake(const std::vector<FrameSet2D>& frame_sets,
                                                    const std::vector<CameraModel>& cameras,
                                                    const CalibrationTarget& target,
                                                    const triangulation::FloorOptions& options) {
  // Before the floor the world frame is the wand solve's (a camera's frame); the default
  // volume is the cameras' reach, which holds in any frame. Only the cameras are passed in, not
  // the wand solve's RMS, so the gates are the default pixel noise's (0.6 px per ray): the
  // L-frame's markers are static, so their centroids are at least as good as the wand's.
  triangulation::Reconstructor reconstructor(cameras, triangulation::ReconstructorOptions{});
  std::vector<std::vector<Eigen::Vector3d>> points_per_frame;
  FrameSet3D set3d;
  for (const FrameSet2D& set : frame_sets) {
    reconstructor.Reconstruct(set, &set3d);
    std::vector<Eigen::Vector3d> points;
    for (const Point3D& point : set3d.points) points.push_back(point.position_world_mm);
    points_per_frame.push_back(std::move(points));
  }
  return triangulation::SolveFloor(points_per_frame, target, cameras, options);
}

double WandCentroidRmsePx(const std::vector<triangulation::WandSample>& samples,
                          const std::vector<FrameSet2D>& frame_sets, const sim::SimWorld& world,
                          int64_t* misidentified_views) {
  if (misidentified_views != nullptr) *misidentified_views = 0;
  std::map<int64_t, const FrameSet2D*> by_index;
  for (const FrameSet2D& set : frame_sets) by_index[set.index] = &set;
  std::vector<sim::MarkerView> truth;
  double sum_sq = 0.0;
  int64_t count = 0;
  for (const triangulation::WandSample& sample : samples) {
    const auto it = by_index.find(sample.frame_index);
    if (it == by_index.end()) continue;
    for (const triangulation::WandView& view : sample.views) {
      const CameraCentroids& camera = it->second->cameras[static_cast<size_t>(view.camera)];
      world.Truth(view.camera, camera.frame_id, &truth);
      if (truth.size() < view.pixels_px.size()) continue;
      // A view more than a pixel off is a misidentification (strays taken for the wand), not
      // centroid noise; the solve drops those as outliers.
      double view_sq = 0.0;
      bool misidentified = false;
      for (size_t m = 0; m < view.pixels_px.size(); ++m) {
        const double sq = (view.pixels_px[m] - truth[m].pixel).squaredNorm();
        misidentified = misidentified || sq > 1.0;
        view_sq += sq;
      }
      if (misidentified) {
        if (misidentified_views != nullptr) ++*misidentified_views;
        continue;
      }
      sum_sq += view_sq;
      count += static_cast<int64_t>(view.pixels_px.size());
    }
  }
  return count > 0 ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0;
}

CalibrationErrors CompareCalibration(const std::vector<CameraModel>& solved,
                                     const std::vector<CameraModel>& truth, bool align) {
  CalibrationErrors errors;
  const size_t n = std::min(solved.size(), truth.size());
  if (n == 0) return errors;
  // true_world_from_solved_world: identity, or the rigid fit of the camera poses.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  if (align) {
    // Rotation: the mean of R_true^T R_solved over cameras (the solved world's rotation into
    // the true one, seen through every camera), projected onto SO(3); translation from the
    // centres. This uses orientations as well as centres, so it is defined for any rig.
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Matrix3d r_true = truth[i].cam_from_world().rotation.toRotationMatrix();
      const Eigen::Matrix3d r_solved = solved[i].cam_from_world().rotation.toRotationMatrix();
      sum += r_true.transpose() * r_solved;
    }
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1;
    rotation = svd.matrixU() * d * svd.matrixV().transpose();
    Eigen::Vector3d mean_true = Eigen::Vector3d::Zero(), mean_solved = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      mean_true += truth[i].center_in_world();
      mean_solved += solved[i].center_in_world();
    }
    translation = (mean_true - rotation * mean_solved) / static_cast<double>(n);
  }
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d center = rotation * solved[i].center_in_world() + translation;
    errors.position_error_mm_max =
        std::max(errors.position_error_mm_max, (center - truth[i].center_in_world()).norm());
    // cam_from_true_world of the solved camera: R_solved * rotation^T.
    const Eigen::Matrix3d r_solved =
        solved[i].cam_from_world().rotation.toRotationMatrix() * rotation.transpose();
    const Eigen::Matrix3d r_true = truth[i].cam_from_world().rotation.toRotationMatrix();
    const double angle = Eigen::AngleAxisd(r_solved * r_true.transpose()).angle();
    errors.rotation_error_deg_max = std::max(errors.rotation_error_deg_max, angle * 180.0 / M_PI);
    const double focal_error = std::abs(solved[i].intrinsics().fx / truth[i].intrinsics().fx - 1.0);
    errors.focal_error_fraction_max = std::max(errors.focal_error_fraction_max, focal_error);
  }
  return errors;
}

}  // namespace mocap::apps
