// SPDX-License-Identifier: Apache-2.0
// Wand calibration: frame selection, essential-matrix initial estimate chained over a maximum
// spanning tree, staged Ceres bundle adjustment with a rigid wand, quality report, and the
// pairwise (no global adjustment) baseline.
#include "triangulation/wand_calibration.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numeric>
#include <queue>
#include <set>
#include <utility>

#include <ceres/ceres.h>
#include <ceres/product_manifold.h>
#include <ceres/rotation.h>
#include <ceres/sphere_manifold.h>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "triangulation/triangulate.h"

namespace mocap::triangulation {
namespace {

// Camera intrinsics block: fx fy cx cy k1 k2 p1 p2 k3 (both focal lengths are solved: the
// simulated and many real sensors have pixels that are square only to about 0.1 %).
constexpr int kNumIntrinsics = 9;
enum IntrinsicIndex { kFx = 0, kFy, kCx, kCy, kK1, kK2, kP1, kP2, kK3 };
// Camera pose block: cam_from_world as a rotation vector (rad) and a translation (mm).
constexpr int kNumPose = 6;
// Wand pose block: linear wand: the world position of marker 0 (mm), then the unit direction
// along the wand (a sphere manifold: 5 degrees of freedom, no roll gauge); any other wand:
// world_from_wand as a rotation vector, then a translation (mm). One block per frame, so the
// wand poses form one independent set for the Schur elimination.
constexpr int kNumWand = 6;

// With up to this many cameras the Schur complement (15 parameters per camera) is small and
// dense: Ceres' guidance is DENSE_SCHUR up to a few hundred camera parameters, SPARSE_SCHUR
// beyond (Ceres Solver documentation, "Solving Non-linear Least Squares", Schur complement).
constexpr int kMaxCamerasDenseSchur = 24;
// Frames used per camera pair for the essential matrix (evenly spread over the shared ones).
constexpr int kMaxPairFrames = 600;
// Frames in the first bundle-adjustment stages (see SolveStaged).
constexpr int kEarlyStageFrames = 500;

// The wand as the solver sees it.
struct WandModel {
  bool linear = true;
  int num_markers = 0;
  int first = 0;  // Markers whose distance is the reported wand length.
  int last = 0;
  double length_mm = 0.0;
  std::vector<double> offsets_mm;                // Linear: position along the wand from marker 0.
  std::vector<Eigen::Vector3d> markers_in_wand;  // Others: positions in the target frame.
};

WandModel MakeWandModel(const CalibrationTarget& wand) {
  WandModel model;
  model.num_markers = static_cast<int>(wand.markers.size());
  model.linear = wand.IsLinear();
  model.first = 0;
  model.last = model.num_markers - 1;
  model.length_mm = wand.DistanceMm(model.first, model.last);
  for (const TargetMarker& m : wand.markers)
    model.markers_in_wand.push_back(m.position_in_target_mm);
  if (model.linear) {
    // Direction from marker 0 to the marker farthest from it; offsets signed along it.
    int far = 0;
    for (int i = 0; i < model.num_markers; ++i) {
      if (wand.DistanceMm(0, i) > wand.DistanceMm(0, far)) far = i;
    }
    const Eigen::Vector3d u = (model.markers_in_wand[far] - model.markers_in_wand[0]).normalized();
    for (const Eigen::Vector3d& m : model.markers_in_wand) {
      model.offsets_mm.push_back((m - model.markers_in_wand[0]).dot(u));
    }
  }
  return model;
}

struct Obs {
  int camera = 0;
  std::vector<Eigen::Vector2d> pixels;
  bool inlier = true;
};

struct WandFrame {
  int64_t frame_index = 0;
  std::vector<Obs> views;
  bool usable = true;  // False when its wand pose could not be initialised.
};

struct CameraBlock {
  std::array<double, kNumIntrinsics> intrinsics{};
  std::array<double, kNumPose> pose{};
};

struct WandBlock {
  std::array<double, kNumWand> p{};
  const double* a() const { return p.data(); }
  const double* b() const { return p.data() + 3; }
};

struct SolveState {
  std::vector<CameraBlock> cameras;
  std::vector<WandBlock> wands;  // One per frame.
};

std::array<double, kNumIntrinsics> IntrinsicsBlock(const Intrinsics& in) {
  const Distortion& d = in.distortion;
  return {in.fx, in.fy, in.cx, in.cy, d.k1, d.k2, d.p1, d.p2, d.k3};
}

Intrinsics IntrinsicsFromBlock(const std::array<double, kNumIntrinsics>& b, int width, int height) {
  Intrinsics in;
  in.width = width;
  in.height = height;
  in.fx = b[kFx];
  in.fy = b[kFy];
  in.cx = b[kCx];
  in.cy = b[kCy];
  in.distortion = {b[kK1], b[kK2], b[kP1], b[kP2], b[kK3]};
  return in;
}

std::array<double, kNumPose> PoseBlock(const Rigid3d& cam_from_world) {
  const Eigen::Vector3d r = RotationVectorFromQuaternion(cam_from_world.rotation);
  const Eigen::Vector3d& t = cam_from_world.translation;
  return {r.x(), r.y(), r.z(), t.x(), t.y(), t.z()};
}

Rigid3d PoseFromBlock(const std::array<double, kNumPose>& b) {
  return Rigid3d(QuaternionFromRotationVector(Eigen::Vector3d(b[0], b[1], b[2])),
                 Eigen::Vector3d(b[3], b[4], b[5]));
}

// Pinhole + Brown–Conrady projection of a world point, as core/camera.cc computes it, minus
// the measured pixel. False (an unusable step for Ceres) when the point is behind the camera.
template <typename T>
bool ProjectResidual(const T* intrinsics, const T* pose, const T* point_in_world,
                     const Eigen::Vector2d& pixel, T* residual) {
  T point_in_cam[3];
  ceres::AngleAxisRotatePoint(pose, point_in_world, point_in_cam);
  point_in_cam[0] += pose[3];
  point_in_cam[1] += pose[4];
  point_in_cam[2] += pose[5];
  if (!(point_in_cam[2] > T(1e-3))) return false;
  const T x = point_in_cam[0] / point_in_cam[2];
  const T y = point_in_cam[1] / point_in_cam[2];
  const T r2 = x * x + y * y;
  const T radial = T(1.0) + r2 * (intrinsics[kK1] + r2 * (intrinsics[kK2] + r2 * intrinsics[kK3]));
  const T xd =
      x * radial + T(2.0) * intrinsics[kP1] * x * y + intrinsics[kP2] * (r2 + T(2.0) * x * x);
  const T yd =
      y * radial + intrinsics[kP1] * (r2 + T(2.0) * y * y) + T(2.0) * intrinsics[kP2] * x * y;
  residual[0] = intrinsics[kFx] * xd + intrinsics[kCx] - T(pixel.x());
  residual[1] = intrinsics[kFy] * yd + intrinsics[kCy] - T(pixel.y());
  return true;
}

// One marker of a linear wand: world point = origin + offset * direction (|direction| = 1 on
// a sphere manifold), so the wand's marker distances are exact by construction.
struct LinearWandResidual {
  LinearWandResidual(const Eigen::Vector2d& pixel, double offset_mm)
      : pixel_(pixel), offset_mm_(offset_mm) {}
  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, const T* wand, T* residual) const {
    const T* origin = wand;
    const T* direction = wand + 3;
    const T point[3] = {origin[0] + T(offset_mm_) * direction[0],
                        origin[1] + T(offset_mm_) * direction[1],
                        origin[2] + T(offset_mm_) * direction[2]};
    return ProjectResidual(intrinsics, pose, point, pixel_, residual);
  }
  Eigen::Vector2d pixel_;
  double offset_mm_;
};

// One marker of a rigid (non-linear) wand: world point = world_from_wand * marker.
struct RigidWandResidual {
  RigidWandResidual(const Eigen::Vector2d& pixel, const Eigen::Vector3d& marker_in_wand)
      : pixel_(pixel), marker_in_wand_(marker_in_wand) {}
  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, const T* wand, T* residual) const {
    const T* rotation = wand;
    const T* translation = wand + 3;
    const T marker[3] = {T(marker_in_wand_.x()), T(marker_in_wand_.y()), T(marker_in_wand_.z())};
    T point[3];
    ceres::AngleAxisRotatePoint(rotation, marker, point);
    for (int k = 0; k < 3; ++k) point[k] += translation[k];
    return ProjectResidual(intrinsics, pose, point, pixel_, residual);
  }
  Eigen::Vector2d pixel_;
  Eigen::Vector3d marker_in_wand_;
};

Eigen::Vector3d WandMarkerInWorld(const WandModel& wand, const WandBlock& block, int marker) {
  if (wand.linear) {
    return Eigen::Vector3d(block.a()) + wand.offsets_mm[marker] * Eigen::Vector3d(block.b());
  }
  const Eigen::Quaterniond q = QuaternionFromRotationVector(Eigen::Vector3d(block.a()));
  return q * wand.markers_in_wand[marker] + Eigen::Vector3d(block.b());
}

// A wand pose from triangulated marker positions (least squares).
WandBlock FitWand(const WandModel& wand, const std::vector<Eigen::Vector3d>& points) {
  WandBlock block;
  const int n = wand.num_markers;
  if (wand.linear) {
    // min sum |o + s_i d - X_i|^2 over o and d, then |d| = 1: d along the covariance of s and X.
    double mean_s = 0.0;
    Eigen::Vector3d mean_x = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      mean_s += wand.offsets_mm[i];
      mean_x += points[i];
    }
    mean_s /= n;
    mean_x /= n;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) d += (wand.offsets_mm[i] - mean_s) * (points[i] - mean_x);
    d.normalize();
    const Eigen::Vector3d o = mean_x - mean_s * d;
    block.p = {o.x(), o.y(), o.z(), d.x(), d.y(), d.z()};
    return block;
  }
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (int i = 0; i < n; ++i) {
    src.col(i) = wand.markers_in_wand[i];
    dst.col(i) = points[i];
  }
  const Eigen::Matrix4d world_from_wand = Eigen::umeyama(src, dst, false);
  const Eigen::Vector3d r = RotationVectorFromQuaternion(
      Eigen::Quaterniond(Eigen::Matrix3d(world_from_wand.block<3, 3>(0, 0))));
  block.p = {
      r.x(), r.y(), r.z(), world_from_wand(0, 3), world_from_wand(1, 3), world_from_wand(2, 3)};
  return block;
}

std::vector<CameraModel> ModelsFromState(const SolveState& state,
                                         const std::vector<std::string>& names,
                                         const std::vector<Intrinsics>& nominal) {
  std::vector<CameraModel> models;
  for (size_t c = 0; c < state.cameras.size(); ++c) {
    models.emplace_back(
        names[c],
        IntrinsicsFromBlock(state.cameras[c].intrinsics, nominal[c].width, nominal[c].height),
        PoseFromBlock(state.cameras[c].pose));
  }
  return models;
}

// Triangulates one marker from the given views (linear, then LM through the full lens model);
// with `drop_above_px` > 0 the worst view is dropped while it reprojects beyond that.
std::optional<Eigen::Vector3d> TriangulateMarker(const std::vector<CameraModel>& cameras,
                                                 std::vector<Observation>* observations,
                                                 double drop_above_px, bool refine) {
  std::vector<Ray> rays;
  while (observations->size() >= 2) {
    rays.clear();
    for (const Observation& o : *observations) {
      const auto dir = cameras[o.camera].RayDirectionInWorld(o.pixel);
      if (dir) rays.push_back(Ray{cameras[o.camera].center_in_world(), *dir});
    }
    auto x = TriangulateRays(rays);
    if (!x) return std::nullopt;
    if (!refine) return x;
    const auto refined = RefinePoint(cameras, *observations, *x);
    if (!refined) return std::nullopt;
    if (drop_above_px <= 0.0) return refined->position_world_mm;
    size_t worst = 0;
    double worst_px = -1.0;
    for (size_t i = 0; i < observations->size(); ++i) {
      const Observation& o = (*observations)[i];
      const double e = ReprojectionErrorPx(cameras[o.camera], refined->position_world_mm, o.pixel);
      if (e > worst_px) {
        worst_px = e;
        worst = i;
      }
    }
    if (worst_px <= drop_above_px) return refined->position_world_mm;
    observations->erase(observations->begin() + static_cast<std::ptrdiff_t>(worst));
  }
  return std::nullopt;
}

// Which intrinsics a bundle-adjustment stage solves.
struct Stage {
  const char* name = "";
  bool focal = true;
  bool principal_point = false;
  bool radial = false;  // k1 k2
  bool tangential = false;
  bool k3 = false;
  double loss_px = 1.0;
  int max_iterations = 50;
  double function_tolerance = 1e-12;  // Tight: the solve is meant to reach the noise floor.
};

std::vector<int> ConstantIntrinsics(const Stage& stage) {
  const std::array<bool, kNumIntrinsics> free = {
      stage.focal,           stage.focal,      stage.principal_point,
      stage.principal_point, stage.radial,     stage.radial,
      stage.tangential,      stage.tangential, stage.k3};
  std::vector<int> constant;
  constant.reserve(kNumIntrinsics);
  for (int i = 0; i < kNumIntrinsics; ++i) {
    if (!free[static_cast<size_t>(i)]) constant.push_back(i);
  }
  return constant;
}

// Cameras taking part in a solve and the one whose pose fixes the gauge (the wand fixes scale).
struct SolveScope {
  std::vector<bool> cameras;
  int gauge_camera = 0;
  bool cameras_constant = false;              // Only the wand poses move.
  const std::vector<bool>* frames = nullptr;  // Frames taking part (all when null).
};

// A frame counts when at least two of its inlier views are of cameras in scope.
bool FrameInScope(const std::vector<WandFrame>& frames, size_t f, const SolveScope& scope) {
  const WandFrame& frame = frames[f];
  if (!frame.usable || (scope.frames != nullptr && !(*scope.frames)[f])) return false;
  int n = 0;
  for (const Obs& v : frame.views) n += (v.inlier && scope.cameras[v.camera]) ? 1 : 0;
  return n >= 2;
}

ceres::Solver::Summary RunBundleAdjustment(const WandModel& wand,
                                           const std::vector<WandFrame>& frames,
                                           const SolveScope& scope, const Stage& stage,
                                           int num_threads, SolveState* state) {
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  const auto loss = std::make_unique<ceres::HuberLoss>(stage.loss_px);
  using LineManifold =
      ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::SphereManifold<3>>;
  const auto line =
      std::make_unique<LineManifold>(ceres::EuclideanManifold<3>(), ceres::SphereManifold<3>());
  const std::vector<int> constant = ConstantIntrinsics(stage);
  std::unique_ptr<ceres::SubsetManifold> subset;
  if (!constant.empty() && static_cast<int>(constant.size()) < kNumIntrinsics) {
    subset = std::make_unique<ceres::SubsetManifold>(kNumIntrinsics, constant);
  }
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  std::vector<bool> camera_used(state->cameras.size(), false);
  int used_cameras = 0;

  for (size_t f = 0; f < frames.size(); ++f) {
    if (!FrameInScope(frames, f, scope)) continue;
    WandBlock& w = state->wands[f];
    for (const Obs& view : frames[f].views) {
      if (!view.inlier || !scope.cameras[view.camera]) continue;
      CameraBlock& cam = state->cameras[view.camera];
      for (int m = 0; m < wand.num_markers; ++m) {
        ceres::CostFunction* cost = nullptr;
        if (wand.linear) {
          cost = new ceres::AutoDiffCostFunction<LinearWandResidual, 2, kNumIntrinsics, kNumPose,
                                                 kNumWand>(
              new LinearWandResidual(view.pixels[m], wand.offsets_mm[m]));
        } else {
          cost = new ceres::AutoDiffCostFunction<RigidWandResidual, 2, kNumIntrinsics, kNumPose,
                                                 kNumWand>(
              new RigidWandResidual(view.pixels[m], wand.markers_in_wand[m]));
        }
        problem.AddResidualBlock(cost, loss.get(), cam.intrinsics.data(), cam.pose.data(),
                                 w.p.data());
      }
      if (!camera_used[view.camera]) {
        camera_used[view.camera] = true;
        ++used_cameras;
      }
    }
    if (wand.linear) problem.SetManifold(w.p.data(), line.get());
    ordering->AddElementToGroup(w.p.data(), 0);
  }
  for (size_t c = 0; c < state->cameras.size(); ++c) {
    if (!camera_used[c]) continue;
    CameraBlock& cam = state->cameras[c];
    if (scope.cameras_constant || constant.size() == static_cast<size_t>(kNumIntrinsics)) {
      problem.SetParameterBlockConstant(cam.intrinsics.data());
    } else if (subset) {
      problem.SetManifold(cam.intrinsics.data(), subset.get());
    }
    if (scope.cameras_constant || static_cast<int>(c) == scope.gauge_camera) {
      problem.SetParameterBlockConstant(cam.pose.data());
    }
    ordering->AddElementToGroup(cam.intrinsics.data(), 1);
    ordering->AddElementToGroup(cam.pose.data(), 1);
  }

  ceres::Solver::Options options;
  if (scope.cameras_constant) {
    // Independent wand poses: the normal equations are block diagonal.
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  } else {
    options.linear_solver_type =
        used_cameras <= kMaxCamerasDenseSchur ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
    options.linear_solver_ordering = ordering;
  }
  options.num_threads = num_threads;
  options.max_num_iterations = stage.max_iterations;
  options.function_tolerance = stage.function_tolerance;
  options.parameter_tolerance = 1e-12;
  options.gradient_tolerance = 1e-14;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  return summary;
}

// Largest marker reprojection error (px) of a view against the frame's wand pose.
double ViewErrorPx(const WandModel& wand, const CameraModel& camera, const WandBlock& w,
                   const Obs& view) {
  double worst = 0.0;
  for (int m = 0; m < wand.num_markers; ++m) {
    worst =
        std::max(worst, ReprojectionErrorPx(camera, WandMarkerInWorld(wand, w, m), view.pixels[m]));
  }
  return worst;
}

// Triangulates every usable frame with `cameras` (nominal or solved) and fits its wand pose;
// views behind a camera, or frames that do not triangulate, are marked.
// With `calibrated` cameras the markers are refined through the lens and a view reprojecting
// beyond `drop_above_px` is left out of each marker, so a stray view does not spoil the start.
void InitialiseWandPoses(const WandModel& wand, const std::vector<CameraModel>& cameras,
                         const std::vector<bool>& solved, std::vector<WandFrame>* frames,
                         SolveState* state, bool calibrated = false, double drop_above_px = 0.0) {
  state->wands.assign(frames->size(), WandBlock{});
  std::vector<Eigen::Vector3d> points(wand.num_markers);
  std::vector<Observation> obs;
  for (size_t f = 0; f < frames->size(); ++f) {
    WandFrame& frame = (*frames)[f];
    frame.usable = true;
    for (int m = 0; m < wand.num_markers && frame.usable; ++m) {
      obs.clear();
      for (const Obs& v : frame.views) {
        if (v.inlier && solved[v.camera]) obs.push_back({v.camera, v.pixels[m]});
      }
      const auto x = obs.size() >= 2 ? TriangulateMarker(cameras, &obs, drop_above_px, calibrated)
                                     : std::nullopt;
      if (!x) {
        frame.usable = false;
      } else {
        points[m] = *x;
      }
    }
    if (!frame.usable) continue;
    state->wands[f] = FitWand(wand, points);
    // Ceres cannot start from a point behind a camera.
    for (Obs& v : frame.views) {
      if (!v.inlier || !solved[v.camera]) continue;
      const Rigid3d& cam_from_world = cameras[v.camera].cam_from_world();
      for (int m = 0; m < wand.num_markers; ++m) {
        if (!((cam_from_world * WandMarkerInWorld(wand, state->wands[f], m)).z() > 1.0)) {
          v.inlier = false;
        }
      }
    }
  }
}

// Camera pair geometry from the essential matrix.
struct PairEstimate {
  int inliers = 0;
  Rigid3d j_from_i;  // Metric (wand-scaled).
};

// Normalised image coordinates with the nominal pinhole (distortion unknown at this point).
cv::Point2d Normalise(const Intrinsics& nominal, const Eigen::Vector2d& pixel) {
  const cv::Matx33d k(nominal.fx, 0, nominal.cx, 0, nominal.fy, nominal.cy, 0, 0, 1);
  std::vector<cv::Point2d> in{{pixel.x(), pixel.y()}}, out;
  cv::undistortPoints(in, out, k, cv::noArray());
  return out[0];
}

std::optional<PairEstimate> EstimatePair(const WandModel& wand,
                                         const std::vector<WandFrame>& frames,
                                         const std::vector<int>& shared, int i, int j,
                                         const std::vector<Intrinsics>& nominal,
                                         const WandCalibrationOptions& options) {
  // Spread the frames used over the shared list.
  std::vector<int> use;
  const int n_shared = static_cast<int>(shared.size());
  const int n_use = std::min(n_shared, kMaxPairFrames);
  for (int k = 0; k < n_use; ++k) use.push_back(shared[static_cast<size_t>(k) * n_shared / n_use]);

  std::vector<cv::Point2d> pi, pj;
  for (int f : use) {
    const Obs* vi = nullptr;
    const Obs* vj = nullptr;
    for (const Obs& v : frames[f].views) {
      if (v.camera == i) vi = &v;
      if (v.camera == j) vj = &v;
    }
    for (int m = 0; m < wand.num_markers; ++m) {
      pi.push_back(Normalise(nominal[i], vi->pixels[m]));
      pj.push_back(Normalise(nominal[j], vj->pixels[m]));
    }
  }
  const double focal = 0.25 * (nominal[i].fx + nominal[i].fy + nominal[j].fx + nominal[j].fy);
  cv::Mat mask;
  const cv::Mat e =
      cv::findEssentialMat(pi, pj, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC,
                           options.ransac_confidence, options.ransac_threshold_px / focal, mask);
  if (e.rows != 3 || e.cols != 3) return std::nullopt;
  cv::Mat r, t;
  const int inliers = cv::recoverPose(e, pi, pj, cv::Mat::eye(3, 3, CV_64F), r, t, mask);
  if (inliers < 5 * wand.num_markers) return std::nullopt;

  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  for (int a = 0; a < 3; ++a) {
    translation(a) = t.at<double>(a);
    for (int b = 0; b < 3; ++b) rotation(a, b) = r.at<double>(a, b);
  }
  // Metric scale: the median ratio of true to triangulated wand length, over frames whose
  // end markers are inliers. Rays in camera i's frame: i at the origin, j at -R^T t.
  const Eigen::Vector3d center_j = -(rotation.transpose() * translation);
  std::vector<double> ratios;
  for (size_t k = 0; k < use.size(); ++k) {
    const size_t base = k * static_cast<size_t>(wand.num_markers);
    const size_t a = base + static_cast<size_t>(wand.first);
    const size_t b = base + static_cast<size_t>(wand.last);
    if (!mask.at<uchar>(static_cast<int>(a)) || !mask.at<uchar>(static_cast<int>(b))) continue;
    Eigen::Vector3d ends[2];
    bool ok = true;
    for (int s = 0; s < 2; ++s) {
      const size_t p = s == 0 ? a : b;
      const Ray rays[2] = {
          {Eigen::Vector3d::Zero(), Eigen::Vector3d(pi[p].x, pi[p].y, 1.0).normalized()},
          {center_j, (rotation.transpose() * Eigen::Vector3d(pj[p].x, pj[p].y, 1.0)).normalized()}};
      const auto x = TriangulateRays(rays);
      if (!x || !(x->z() > 0.0)) {
        ok = false;
        break;
      }
      ends[s] = *x;
    }
    const double observed = (ends[1] - ends[0]).norm();
    if (ok && observed > 1e-9) ratios.push_back(wand.length_mm / observed);
  }
  if (ratios.size() < 5) return std::nullopt;
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2),
                   ratios.end());
  const double scale = ratios[ratios.size() / 2];
  PairEstimate pair;
  pair.inliers = inliers;
  pair.j_from_i = Rigid3d(Eigen::Quaterniond(rotation), scale * translation);
  return pair;
}

// A tree edge: `child` is chained from `parent`; child_from_parent is metric.
struct TreeEdge {
  int parent = 0;
  int child = 0;
  Rigid3d child_from_parent;
};

struct CameraGraph {
  int root = -1;
  std::vector<TreeEdge> edges;  // In the order cameras join the tree (parents first).
  std::vector<bool> in_tree;
};

// Pairwise estimates for every pair of solvable cameras, then a maximum spanning tree (Prim)
// rooted at the camera with the largest total inlier weight.
CameraGraph BuildCameraGraph(const WandModel& wand, const std::vector<WandFrame>& frames,
                             const std::vector<bool>& solvable,
                             const std::vector<Intrinsics>& nominal,
                             const WandCalibrationOptions& options) {
  const int n = static_cast<int>(solvable.size());
  std::vector<std::vector<std::vector<int>>> shared(n, std::vector<std::vector<int>>(n));
  for (size_t f = 0; f < frames.size(); ++f) {
    const auto& views = frames[f].views;
    for (size_t a = 0; a < views.size(); ++a) {
      for (size_t b = a + 1; b < views.size(); ++b) {
        if (!views[a].inlier || !views[b].inlier) continue;
        const int i = std::min(views[a].camera, views[b].camera);
        const int j = std::max(views[a].camera, views[b].camera);
        if (solvable[i] && solvable[j]) shared[i][j].push_back(static_cast<int>(f));
      }
    }
  }
  std::vector<std::vector<std::optional<PairEstimate>>> pairs(
      n, std::vector<std::optional<PairEstimate>>(n));
  std::vector<double> strength(n, 0.0);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (static_cast<int>(shared[i][j].size()) < options.min_pair_frames) continue;
      pairs[i][j] = EstimatePair(wand, frames, shared[i][j], i, j, nominal, options);
      if (pairs[i][j]) {
        strength[i] += pairs[i][j]->inliers;
        strength[j] += pairs[i][j]->inliers;
      }
    }
  }
  CameraGraph graph;
  graph.in_tree.assign(n, false);
  for (int c = 0; c < n; ++c) {
    if (solvable[c] && strength[c] > 0 && (graph.root < 0 || strength[c] > strength[graph.root])) {
      graph.root = c;
    }
  }
  if (graph.root < 0) return graph;
  graph.in_tree[graph.root] = true;
  while (true) {
    int best_parent = -1, best_child = -1, best_weight = 0;
    for (int p = 0; p < n; ++p) {
      if (!graph.in_tree[p]) continue;
      for (int c = 0; c < n; ++c) {
        if (graph.in_tree[c]) continue;
        const auto& pair = pairs[std::min(p, c)][std::max(p, c)];
        if (pair && pair->inliers > best_weight) {
          best_weight = pair->inliers;
          best_parent = p;
          best_child = c;
        }
      }
    }
    if (best_child < 0) break;
    const PairEstimate& pair =
        *pairs[std::min(best_parent, best_child)][std::max(best_parent, best_child)];
    TreeEdge edge;
    edge.parent = best_parent;
    edge.child = best_child;
    // Pairs are estimated as j_from_i with i < j.
    edge.child_from_parent = best_parent < best_child ? pair.j_from_i : pair.j_from_i.Inverse();
    graph.edges.push_back(edge);
    graph.in_tree[best_child] = true;
  }
  return graph;
}

// Re-estimates every non-gauge camera's pose by PnP against wand markers triangulated with the
// current (chained) cameras, which makes the chained poses consistent with one another.
void RefinePosesByPnp(const WandModel& wand, const std::vector<WandFrame>& frames,
                      const std::vector<bool>& solved, int gauge_camera,
                      std::vector<CameraModel>* cameras) {
  const int n = static_cast<int>(cameras->size());
  std::vector<std::vector<cv::Point3d>> object(n);
  std::vector<std::vector<cv::Point2d>> image(n);
  std::vector<Observation> obs;
  for (const WandFrame& frame : frames) {
    for (int m = 0; m < wand.num_markers; ++m) {
      obs.clear();
      for (const Obs& v : frame.views) {
        if (v.inlier && solved[v.camera]) obs.push_back({v.camera, v.pixels[m]});
      }
      if (obs.size() < 2) continue;
      const auto x = TriangulateMarker(*cameras, &obs, 0.0, false);
      if (!x) continue;
      for (const Obs& v : frame.views) {
        if (!v.inlier || !solved[v.camera]) continue;
        object[v.camera].emplace_back(x->x(), x->y(), x->z());
        image[v.camera].emplace_back(v.pixels[m].x(), v.pixels[m].y());
      }
    }
  }
  for (int c = 0; c < n; ++c) {
    if (!solved[c] || c == gauge_camera || object[c].size() < 12) continue;
    const Intrinsics& in = (*cameras)[c].intrinsics();
    const cv::Matx33d k(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
    const Rigid3d& pose = (*cameras)[c].cam_from_world();
    const Eigen::Vector3d r0 = RotationVectorFromQuaternion(pose.rotation);
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << r0.x(), r0.y(), r0.z());
    cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(),
                    pose.translation.z());
    std::vector<int> inliers;
    // Generous threshold: the lens is nominal and distortion still unmodelled.
    const bool ok = cv::solvePnPRansac(object[c], image[c], k, cv::noArray(), rvec, tvec, true, 200,
                                       12.0f, 0.999, inliers, cv::SOLVEPNP_ITERATIVE);
    if (!ok || inliers.size() < object[c].size() / 2) continue;
    const Eigen::Vector3d r(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2));
    const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
    (*cameras)[c].set_cam_from_world(Rigid3d(QuaternionFromRotationVector(r), t));
  }
}

// The coverage cell of a pixel.
int CellOf(const Intrinsics& in, int cols, int rows, const Eigen::Vector2d& pixel) {
  const int col =
      std::clamp(static_cast<int>(std::floor((pixel.x() + 0.5) / in.width * cols)), 0, cols - 1);
  const int row =
      std::clamp(static_cast<int>(std::floor((pixel.y() + 0.5) / in.height * rows)), 0, rows - 1);
  return row * cols + col;
}

// Greedy frame selection: each camera's cells have diminishing returns (a view adds
// 1 / (1 + views already in the cell) per cell its markers touch), so frames that fill cells
// still short of views, and frames seen by many cameras, come first. The gains only shrink as
// frames are chosen (the objective is submodular), so the lazy greedy evaluation is exact
// (Minoux, "Accelerated greedy algorithms for maximizing submodular set functions", 1978).
std::vector<int> SelectFrames(const std::vector<WandFrame>& frames,
                              const std::vector<Intrinsics>& nominal,
                              const WandCalibrationOptions& options) {
  const int cells = options.coverage_cols * options.coverage_rows;
  std::vector<std::vector<int>> counts(nominal.size(), std::vector<int>(cells, 0));
  std::vector<std::vector<std::pair<int, int>>> frame_cells(frames.size());  // (camera, cell)
  for (size_t f = 0; f < frames.size(); ++f) {
    for (const Obs& v : frames[f].views) {
      if (!v.inlier) continue;
      std::set<int> touched;
      for (const Eigen::Vector2d& p : v.pixels) {
        touched.insert(CellOf(nominal[v.camera], options.coverage_cols, options.coverage_rows, p));
      }
      for (int cell : touched) frame_cells[f].emplace_back(v.camera, cell);
    }
  }
  std::vector<int> selected;
  if (static_cast<int>(frames.size()) <= options.max_frames) {
    for (size_t f = 0; f < frames.size(); ++f) selected.push_back(static_cast<int>(f));
    return selected;
  }
  auto gain = [&](size_t f) {
    double g = 0.0;
    for (const auto& [camera, cell] : frame_cells[f]) g += 1.0 / (1.0 + counts[camera][cell]);
    return g;
  };
  std::priority_queue<std::pair<double, int>> heap;
  for (size_t f = 0; f < frames.size(); ++f) heap.emplace(gain(f), static_cast<int>(f));
  while (!heap.empty() && static_cast<int>(selected.size()) < options.max_frames) {
    const auto [stale, f] = heap.top();
    heap.pop();
    const double g = gain(static_cast<size_t>(f));
    if (!heap.empty() && g < heap.top().first - 1e-12) {
      heap.emplace(g, f);
      continue;
    }
    selected.push_back(f);
    for (const auto& [camera, cell] : frame_cells[static_cast<size_t>(f)]) ++counts[camera][cell];
  }
  std::sort(selected.begin(), selected.end());
  return selected;
}

std::string Percent(double fraction) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%.0f%%", 100.0 * fraction);
  return buf;
}

std::string Fixed(double value, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

// Plain advice on where a camera lacks wand samples. A cell is weak with fewer than a quarter
// of the median cell's views; the advice names the image quadrant with the largest share of
// weak cells, or the half when its two quadrants are about as weak, or the edges when only
// border cells are weak on every side.
std::string CoverageAdvice(const std::vector<int>& cell_views, int cols, int rows) {
  std::vector<int> sorted = cell_views;
  std::sort(sorted.begin(), sorted.end());
  const int median = sorted[sorted.size() / 2];
  const double weak_below = std::max(1.0, 0.25 * median);
  // Quadrants: 0 upper left, 1 upper right, 2 lower left, 3 lower right. A cell on a middle
  // row or column (odd grid sizes) counts half in each neighbouring quadrant.
  std::array<double, 4> weak{}, total{};
  int weak_cells = 0;
  bool border_only = true;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const bool is_weak = cell_views[static_cast<size_t>(r * cols + c)] < weak_below;
      if (is_weak) {
        ++weak_cells;
        border_only = border_only && (r == 0 || c == 0 || r == rows - 1 || c == cols - 1);
      }
      const double x = (c + 0.5) / cols - 0.5, y = (r + 0.5) / rows - 0.5;  // Cell centre.
      for (int q = 0; q < 4; ++q) {
        const double wx = x == 0.0 ? 0.5 : ((q % 2 == 1) == (x > 0.0) ? 1.0 : 0.0);
        const double wy = y == 0.0 ? 0.5 : ((q / 2 == 1) == (y > 0.0) ? 1.0 : 0.0);
        total[q] += wx * wy;
        weak[q] += is_weak ? wx * wy : 0.0;
      }
    }
  }
  if (weak_cells == 0) return "";
  std::array<double, 4> share{};
  for (int q = 0; q < 4; ++q) share[q] = total[q] > 0.0 ? weak[q] / total[q] : 0.0;
  const int best = static_cast<int>(std::max_element(share.begin(), share.end()) - share.begin());
  const double lowest = *std::min_element(share.begin(), share.end());
  if (lowest >= 0.8 * share[best] || share[best] < 0.25) {
    return border_only ? "wave near the edges of its view (closer to the camera)"
                       : "wave across the whole of its view";
  }
  static const char* kQuadrants[] = {"upper left", "upper right", "lower left", "lower right"};
  const int beside = best ^ 1;  // Same row of quadrants: the half is upper or lower.
  const int below = best ^ 2;   // Same column: the half is left or right.
  if (share[beside] >= 0.8 * share[best] && share[beside] >= share[below]) {
    return std::string("wave in the ") + (best / 2 == 0 ? "upper" : "lower") + " half of its view";
  }
  if (share[below] >= 0.8 * share[best]) {
    return std::string("wave in the ") + (best % 2 == 0 ? "left" : "right") + " half of its view";
  }
  return std::string("wave ") + kQuadrants[best] + " of its view";
}

// The rating follows the reprojection RMS; too few views cap it at "fair", thin image
// coverage (distortion extrapolated towards the borders) at "good" or "fair".
std::string Rating(double rms_px, int views, double coverage,
                   const WandCalibrationOptions& options) {
  int rank = rms_px <= 0.3 ? 3 : rms_px <= 0.6 ? 2 : rms_px <= 1.0 ? 1 : 0;
  if (views < options.min_views_warn) rank = std::min(rank, 1);
  if (coverage < 0.75) rank = std::min(rank, 2);
  if (coverage < 0.4) rank = std::min(rank, 1);
  static const char* kRatings[] = {"poor", "fair", "good", "excellent"};
  return kRatings[rank];
}

int RatingRank(const std::string& rating) {
  if (rating == "excellent") return 3;
  if (rating == "good") return 2;
  if (rating == "fair") return 1;
  return 0;
}

struct PreparedInput {
  WandModel wand;
  std::vector<WandFrame> all;       // Every valid sample with two or more usable views.
  std::vector<WandFrame> selected;  // Those chosen for the solve.
  std::vector<bool> solvable;
  std::vector<int> offered_views;  // Per camera, among all frames.
  std::vector<std::string> warnings;
  int frames_total = 0;
};

Status CheckInputs(const CalibrationTarget& wand, const std::vector<std::string>& names,
                   const std::vector<Intrinsics>& nominal, const WandCalibrationOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  if (names.size() != nominal.size()) {
    return Status::Error("wand calibration: " + std::to_string(names.size()) +
                         " camera names but " + std::to_string(nominal.size()) + " nominal lenses");
  }
  if (names.size() < 2) return Status::Error("wand calibration: needs at least 2 cameras");
  if (wand.markers.size() < 2 || !(wand.LengthMm() > 0.0)) {
    return Status::Error("wand calibration: wand '" + wand.name +
                         "' needs at least 2 distinct markers");
  }
  for (size_t c = 0; c < nominal.size(); ++c) {
    const Intrinsics& in = nominal[c];
    if (in.width <= 0 || in.height <= 0 || !(in.fx > 0.0) || !(in.fy > 0.0) ||
        !std::isfinite(in.cx) || !std::isfinite(in.cy)) {
      return Status::Error("wand calibration: " + names[c] +
                           ": nominal lens needs a positive size and focal length");
    }
  }
  return Status::Ok();
}

PreparedInput PrepareInput(std::span<const WandSample> samples, const CalibrationTarget& target,
                           const std::vector<std::string>& names,
                           const std::vector<Intrinsics>& nominal,
                           const WandCalibrationOptions& options) {
  PreparedInput in;
  in.wand = MakeWandModel(target);
  in.frames_total = static_cast<int>(samples.size());
  const int n = static_cast<int>(names.size());
  int bad_views = 0;
  for (const WandSample& sample : samples) {
    WandFrame frame;
    frame.frame_index = sample.frame_index;
    std::vector<bool> seen(n, false);
    for (const WandView& view : sample.views) {
      bool ok = view.camera >= 0 && view.camera < n &&
                view.pixels_px.size() == static_cast<size_t>(in.wand.num_markers);
      if (ok) ok = !seen[view.camera];
      if (ok) {
        for (const Eigen::Vector2d& p : view.pixels_px) ok = ok && p.allFinite();
      }
      if (!ok) {
        ++bad_views;
        continue;
      }
      seen[view.camera] = true;
      frame.views.push_back({view.camera, view.pixels_px, true});
    }
    if (frame.views.size() >= 2) in.all.push_back(std::move(frame));
  }
  if (bad_views > 0) {
    in.warnings.push_back(std::to_string(bad_views) +
                          " wand views ignored (unknown camera, repeated camera or wrong marker "
                          "count)");
  }
  // Cameras with too few views are left out; that can leave frames with a single view, which
  // can drop other cameras below the limit in turn.
  in.solvable.assign(n, true);
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<int> views(n, 0);
    for (const WandFrame& f : in.all) {
      int k = 0;
      for (const Obs& v : f.views) k += in.solvable[v.camera] ? 1 : 0;
      if (k < 2) continue;
      for (const Obs& v : f.views) views[v.camera] += in.solvable[v.camera] ? 1 : 0;
    }
    for (int c = 0; c < n; ++c) {
      if (in.solvable[c] && views[c] < options.min_views_to_solve) {
        in.solvable[c] = false;
        changed = true;
      }
    }
    in.offered_views = views;
  }
  for (WandFrame& f : in.all) {
    for (Obs& v : f.views) v.inlier = in.solvable[v.camera];
  }
  std::erase_if(in.all, [](const WandFrame& f) {
    return std::count_if(f.views.begin(), f.views.end(), [](const Obs& v) { return v.inlier; }) < 2;
  });
  for (int c = 0; c < n; ++c) {
    if (!in.solvable[c]) {
      in.warnings.push_back(names[c] + ": not solved: only " + std::to_string(in.offered_views[c]) +
                            " wand views shared with another camera (need " +
                            std::to_string(options.min_views_to_solve) +
                            "); it is left out: wave where it can see the wand");
    }
  }
  const std::vector<int> chosen = SelectFrames(in.all, nominal, options);
  for (int f : chosen) in.selected.push_back(in.all[static_cast<size_t>(f)]);
  return in;
}

// Wand poses of `frames` against fixed cameras (the rigid wand makes a stray view stand out
// even among two): a view beyond the outlier threshold is dropped, the worst of a frame first;
// a frame of two views that disagree is dropped whole (which of the two is wrong is unknown).
// Returns the number of views and frames dropped.
int FitWandsWithFixedCameras(const WandModel& wand, const std::vector<CameraModel>& cameras,
                             const std::vector<bool>& solved, const WandCalibrationOptions& options,
                             std::vector<WandFrame>* frames, SolveState* state) {
  state->cameras.clear();
  for (const CameraModel& c : cameras) {
    state->cameras.push_back({IntrinsicsBlock(c.intrinsics()), PoseBlock(c.cam_from_world())});
  }
  InitialiseWandPoses(wand, cameras, solved, frames, state, true, options.outlier_threshold_px);
  SolveScope scope;
  scope.cameras = solved;
  scope.cameras_constant = true;
  // Only good enough to tell strays apart: the frames are independent, so one slow frame
  // would otherwise hold every other one to the tight tolerance.
  Stage fit;
  fit.name = "wand poses";
  fit.loss_px = options.robust_loss_px;
  fit.max_iterations = 25;
  fit.function_tolerance = 1e-8;
  RunBundleAdjustment(wand, *frames, scope, fit, options.num_threads, state);
  int dropped_total = 0;
  constexpr int kRounds = 4;
  for (int round = 0; round < kRounds; ++round) {
    const bool last = round == kRounds - 1;
    int dropped = 0;
    for (size_t f = 0; f < frames->size(); ++f) {
      WandFrame& frame = (*frames)[f];
      if (!FrameInScope(*frames, f, scope)) continue;
      Obs* worst = nullptr;
      double worst_px = options.outlier_threshold_px;
      int inliers = 0;
      for (Obs& v : frame.views) {
        if (!v.inlier || !solved[v.camera]) continue;
        ++inliers;
        const double e = ViewErrorPx(wand, cameras[v.camera], state->wands[f], v);
        if (e > worst_px) {
          worst_px = e;
          worst = &v;
        }
      }
      if (worst == nullptr) continue;
      ++dropped;
      // Still inconsistent after the last round (several strays): the frame is left out.
      if (inliers > 2 && !last) {
        worst->inlier = false;
      } else {
        frame.usable = false;
      }
    }
    dropped_total += dropped;
    if (dropped == 0 || last) break;
    RunBundleAdjustment(wand, *frames, scope, fit, options.num_threads, state);
  }
  return dropped_total;
}

// The staged solve (shared by the global solver and the pairwise baseline):
//  A: poses, wand poses and focal lengths with distortion held at zero and a wide robust scale,
//     so the wrong nominal lens and the unmodelled distortion do not pull the poses away;
//  B: every intrinsic the options free, still with a widened scale;
//  outlier views dropped; C: the final solve with the configured Huber scale.
struct StagedResult {
  int outlier_views = 0;
  ceres::Solver::Summary final_summary;
  int iterations = 0;
};

StagedResult SolveStaged(const WandModel& wand, std::vector<WandFrame>* frames,
                         const SolveScope& scope, const std::vector<std::string>& names,
                         const std::vector<Intrinsics>& nominal,
                         const WandCalibrationOptions& options, SolveState* state,
                         const CalibrationProgress& progress) {
  StagedResult result;
  auto report = [&](const Stage& stage, const ceres::Solver::Summary& s) {
    result.iterations += static_cast<int>(s.iterations.size());
    if (progress) {
      progress(std::string("bundle adjustment ") + stage.name + ": " +
               std::to_string(s.iterations.size()) + " iterations, cost " +
               Fixed(s.initial_cost, 1) + " -> " + Fixed(s.final_cost, 3) + " (" + s.message + ")");
    }
  };
  // Stages A and B run on an evenly spread subset: lenses and poses settle on a few hundred
  // frames, and every frame joins only once they are close, which saves most of the cost of
  // the early iterations.
  std::vector<bool> subset(frames->size(), false);
  int in_scope = 0;
  for (size_t f = 0; f < frames->size(); ++f) in_scope += FrameInScope(*frames, f, scope) ? 1 : 0;
  const int stride = std::max(1, in_scope / kEarlyStageFrames);
  for (size_t f = 0, k = 0; f < frames->size(); ++f) {
    if (FrameInScope(*frames, f, scope)) subset[f] = k++ % static_cast<size_t>(stride) == 0;
  }
  SolveScope early = scope;
  early.frames = &subset;

  Stage a;
  a.name = "A (poses, focal; subset)";
  a.focal = true;
  a.loss_px = std::max(8.0, 8.0 * options.robust_loss_px);
  a.max_iterations = std::min(options.max_iterations, 50);
  report(a, RunBundleAdjustment(wand, *frames, early, a, options.num_threads, state));

  Stage b;
  b.name = "B (all intrinsics; subset)";
  b.principal_point = options.refine_principal_point;
  b.radial = true;
  b.tangential = options.refine_tangential;
  b.k3 = options.refine_k3;
  b.loss_px = std::max(3.0, 3.0 * options.robust_loss_px);
  b.max_iterations = options.max_iterations;
  report(b, RunBundleAdjustment(wand, *frames, early, b, options.num_threads, state));

  // Every frame's wand pose against the cameras of stage B (strays dropped there), then the
  // final solve, repeated while views still reproject beyond the outlier threshold.
  {
    SolveState fitted;
    const int dropped = FitWandsWithFixedCameras(wand, ModelsFromState(*state, names, nominal),
                                                 scope.cameras, options, frames, &fitted);
    state->wands = std::move(fitted.wands);
    result.outlier_views += dropped;
    if (progress && dropped > 0) {
      progress("outliers: dropped " + std::to_string(dropped) + " views beyond " +
               Fixed(options.outlier_threshold_px, 1) + " px");
    }
  }
  Stage c = b;
  c.name = "C (final)";
  c.loss_px = options.robust_loss_px;
  for (int round = 0;; ++round) {
    result.final_summary = RunBundleAdjustment(wand, *frames, scope, c, options.num_threads, state);
    report(c, result.final_summary);
    if (round == 3) break;
    const std::vector<CameraModel> models = ModelsFromState(*state, names, nominal);
    int dropped = 0;
    for (size_t f = 0; f < frames->size(); ++f) {
      WandFrame& frame = (*frames)[f];
      if (!FrameInScope(*frames, f, scope)) continue;
      for (Obs& v : frame.views) {
        if (!v.inlier || !scope.cameras[v.camera]) continue;
        if (ViewErrorPx(wand, models[v.camera], state->wands[f], v) >
            options.outlier_threshold_px) {
          v.inlier = false;
          ++dropped;
        }
      }
    }
    result.outlier_views += dropped;
    if (dropped == 0) break;
    if (progress) {
      progress("outliers: dropped " + std::to_string(dropped) + " more views beyond " +
               Fixed(options.outlier_threshold_px, 1) + " px");
    }
  }
  return result;
}

// Per camera quality, rig RMS and the wand length over every offered frame.
void FillReport(const WandModel& wand, const std::vector<WandFrame>& all,
                const std::vector<WandFrame>& solved_frames, const SolveState& state,
                const std::vector<CameraModel>& cameras, const std::vector<bool>& solved,
                const std::vector<std::string>& names, const WandCalibrationOptions& options,
                WandCalibrationReport* report) {
  const int n = static_cast<int>(cameras.size());
  const int cells = options.coverage_cols * options.coverage_rows;
  std::vector<double> sum_sq(n, 0.0);
  std::vector<int> markers(n, 0), views(n, 0);
  std::vector<std::vector<int>> cell_views(n, std::vector<int>(cells, 0));
  double rig_sum_sq = 0.0;
  int rig_markers = 0;
  for (size_t f = 0; f < solved_frames.size(); ++f) {
    const WandFrame& frame = solved_frames[f];
    int k = 0;
    for (const Obs& v : frame.views) k += (v.inlier && solved[v.camera]) ? 1 : 0;
    if (!frame.usable || k < 2) continue;
    for (const Obs& v : frame.views) {
      if (!v.inlier || !solved[v.camera]) continue;
      ++views[v.camera];
      std::set<int> touched;
      for (int m = 0; m < wand.num_markers; ++m) {
        const double e = ReprojectionErrorPx(
            cameras[v.camera], WandMarkerInWorld(wand, state.wands[f], m), v.pixels[m]);
        if (std::isfinite(e)) {
          sum_sq[v.camera] += e * e;
          ++markers[v.camera];
          rig_sum_sq += e * e;
          ++rig_markers;
        }
        touched.insert(CellOf(cameras[v.camera].intrinsics(), options.coverage_cols,
                              options.coverage_rows, v.pixels[m]));
      }
      for (int cell : touched) ++cell_views[v.camera][cell];
    }
  }
  report->cameras.clear();
  int worst_rank = 3;
  for (int c = 0; c < n; ++c) {
    CameraCalibrationQuality q;
    q.name = names[c];
    q.solved = solved[c];
    q.views = solved[c] ? views[c] : 0;
    q.cell_views = cell_views[c];
    q.coverage = static_cast<double>(std::count_if(q.cell_views.begin(), q.cell_views.end(),
                                                   [](int v) { return v > 0; })) /
                 cells;
    if (!solved[c]) {
      q.rating = "poor";
      q.advice = "not calibrated: wave where it can see the wand";
      worst_rank = 0;
      report->cameras.push_back(q);
      continue;
    }
    q.reprojection_rms_px = markers[c] > 0 ? std::sqrt(sum_sq[c] / markers[c]) : 0.0;
    q.rating = Rating(q.reprojection_rms_px, q.views, q.coverage, options);
    q.advice = CoverageAdvice(q.cell_views, options.coverage_cols, options.coverage_rows);
    if (q.views < options.min_views_warn) {
      report->warnings.push_back(names[c] + ": only " + std::to_string(q.views) +
                                 " wand views (want " + std::to_string(options.min_views_warn) +
                                 ")");
      if (q.advice.empty()) q.advice = "wave more where it can see the wand";
    }
    if (q.reprojection_rms_px > 1.0) {
      q.advice += std::string(q.advice.empty() ? "" : "; ") +
                  "high reprojection error: check its lens, focus and marker detection";
    }
    worst_rank = std::min(worst_rank, RatingRank(q.rating));
    report->cameras.push_back(q);
  }
  static const char* kRatings[] = {"poor", "fair", "good", "excellent"};
  report->rig_rating = kRatings[worst_rank];
  report->reprojection_rms_px = rig_markers > 0 ? std::sqrt(rig_sum_sq / rig_markers) : 0.0;

  // Wand length: each end marker triangulated on its own (no wand constraint) from the views
  // that agree with a rigid wand through the solved cameras.
  std::vector<WandFrame> frames = all;
  SolveState fitted;
  FitWandsWithFixedCameras(wand, cameras, solved, options, &frames, &fitted);
  SolveScope scope;
  scope.cameras = solved;
  double sum = 0.0, sum2 = 0.0;
  int count = 0;
  std::vector<Observation> obs;
  for (size_t f = 0; f < frames.size(); ++f) {
    if (!FrameInScope(frames, f, scope)) continue;
    const WandFrame& frame = frames[f];
    Eigen::Vector3d ends[2];
    bool ok = true;
    for (int s = 0; s < 2 && ok; ++s) {
      const int m = s == 0 ? wand.first : wand.last;
      obs.clear();
      for (const Obs& v : frame.views) {
        if (v.inlier && solved[v.camera]) obs.push_back({v.camera, v.pixels[m]});
      }
      const auto x = TriangulateMarker(cameras, &obs, 0.0, true);
      if (!x) ok = false;
      if (ok) ends[s] = *x;
    }
    if (!ok) continue;
    const double error = (ends[1] - ends[0]).norm() - wand.length_mm;
    sum += error;
    sum2 += error * error;
    ++count;
  }
  if (count > 0) {
    report->wand_length_error_mm_mean = sum / count;
    report->wand_length_error_mm_std = std::sqrt(std::max(
        0.0, sum2 / count - report->wand_length_error_mm_mean * report->wand_length_error_mm_mean));
  }
}

std::string SummaryLine(const ceres::Solver::Summary& s, int total_iterations) {
  return std::to_string(total_iterations) +
         " iterations in all; final solve: " + std::to_string(s.iterations.size()) +
         " iterations, cost " + Fixed(s.final_cost, 4) + ", " +
         std::to_string(s.num_residual_blocks) + " residual blocks, " +
         (s.IsSolutionUsable() ? "usable" : "NOT usable") + " (" + s.message + ")";
}

std::vector<CameraModel> Finalise(const SolveState& state, const std::vector<bool>& solved,
                                  const std::vector<std::string>& names,
                                  const std::vector<Intrinsics>& nominal) {
  std::vector<CameraModel> models = ModelsFromState(state, names, nominal);
  for (size_t c = 0; c < models.size(); ++c) {
    if (!solved[c]) models[c] = CameraModel(names[c], nominal[c], Rigid3d());
  }
  return models;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Solved camera set from the spanning tree (cameras off the tree are left out with a warning).
std::vector<bool> SolvedFromGraph(const CameraGraph& graph, const std::vector<bool>& solvable,
                                  const std::vector<std::string>& names,
                                  std::vector<std::string>* warnings) {
  std::vector<bool> solved(solvable.size(), false);
  for (size_t c = 0; c < solvable.size(); ++c) {
    solved[c] = graph.root >= 0 && graph.in_tree[c];
    if (solvable[c] && !solved[c]) {
      warnings->push_back(names[c] +
                          ": not solved: no relative pose to the other cameras (too few wand "
                          "frames seen together with them); it is left out");
    }
  }
  return solved;
}

void DropUnsolvedViews(const std::vector<bool>& solved, std::vector<WandFrame>* frames) {
  for (WandFrame& f : *frames) {
    for (Obs& v : f.views) v.inlier = v.inlier && solved[v.camera];
  }
}

}  // namespace

Status WandCalibrationOptions::Check() const {
  auto error = [](const std::string& what) { return Status::Error("wand calibration: " + what); };
  if (max_frames < 10) return error("max_frames must be at least 10");
  if (coverage_cols < 1 || coverage_cols > 64) return error("coverage_cols must be in 1..64");
  if (coverage_rows < 1 || coverage_rows > 64) return error("coverage_rows must be in 1..64");
  if (min_views_to_solve < 10) return error("min_views_to_solve must be at least 10");
  if (min_views_warn < min_views_to_solve) {
    return error("min_views_warn must be at least min_views_to_solve");
  }
  if (min_pair_frames < 8) return error("min_pair_frames must be at least 8");
  if (!(ransac_threshold_px > 0.0)) return error("ransac_threshold_px must be > 0");
  if (!(ransac_confidence > 0.0 && ransac_confidence < 1.0)) {
    return error("ransac_confidence must be in (0, 1)");
  }
  if (!(robust_loss_px > 0.0)) return error("robust_loss_px must be > 0");
  if (!(outlier_threshold_px > 0.0)) return error("outlier_threshold_px must be > 0");
  if (max_iterations < 1) return error("max_iterations must be at least 1");
  if (num_threads < 1) return error("num_threads must be at least 1");
  return Status::Ok();
}

std::string WandCalibrationReport::Table() const {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof(line), "%-12s %7s %8s %9s  %-10s %s\n", "camera", "views", "RMS px",
                "coverage", "rating", "advice");
  out += line;
  for (const CameraCalibrationQuality& q : cameras) {
    std::snprintf(line, sizeof(line), "%-12s %7d %8s %9s  %-10s %s\n", q.name.c_str(), q.views,
                  q.solved ? Fixed(q.reprojection_rms_px, 3).c_str() : "-",
                  Percent(q.coverage).c_str(), q.rating.c_str(), q.advice.c_str());
    out += line;
  }
  std::snprintf(line, sizeof(line),
                "rig: RMS %.3f px, wand length error %+.3f mm (std %.3f mm), %d of %d frames "
                "used, %d outlier views, solved in %.1f s, rating %s\n",
                reprojection_rms_px, wand_length_error_mm_mean, wand_length_error_mm_std,
                frames_used, frames_total, outlier_views, solve_seconds, rig_rating.c_str());
  out += line;
  for (const std::string& w : warnings) out += "warning: " + w + "\n";
  return out;
}

StatusOr<WandCalibrationResult> CalibrateFromWand(std::span<const WandSample> samples,
                                                  const CalibrationTarget& wand,
                                                  const std::vector<std::string>& names,
                                                  const std::vector<Intrinsics>& nominal,
                                                  const WandCalibrationOptions& options,
                                                  const CalibrationProgress& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (Status s = CheckInputs(wand, names, nominal, options); !s.ok()) return s;
  PreparedInput in = PrepareInput(samples, wand, names, nominal, options);
  const int n = static_cast<int>(names.size());
  if (progress) {
    progress("sampling: " + std::to_string(in.selected.size()) + " of " +
             std::to_string(in.all.size()) + " wand frames seen by two or more cameras");
  }

  const CameraGraph graph = BuildCameraGraph(in.wand, in.selected, in.solvable, nominal, options);
  const std::vector<bool> solved = SolvedFromGraph(graph, in.solvable, names, &in.warnings);
  const int num_solved = static_cast<int>(std::count(solved.begin(), solved.end(), true));
  if (num_solved < 2) {
    return Status::Error("wand calibration: no two cameras share enough wand frames (need " +
                         std::to_string(options.min_pair_frames) +
                         " per pair); wave the wand where several cameras see it");
  }
  DropUnsolvedViews(solved, &in.selected);
  DropUnsolvedViews(solved, &in.all);
  if (progress) {
    progress("initial estimate: " + std::to_string(num_solved) + " of " + std::to_string(n) +
             " cameras, root " + names[graph.root]);
  }

  // Chain the tree from the root (its frame is the world until the floor calibration).
  std::vector<CameraModel> initial;
  for (int c = 0; c < n; ++c) initial.emplace_back(names[c], nominal[c], Rigid3d());
  for (const TreeEdge& e : graph.edges) {
    initial[e.child].set_cam_from_world(e.child_from_parent * initial[e.parent].cam_from_world());
  }
  for (int round = 0; round < 2; ++round) {
    RefinePosesByPnp(in.wand, in.selected, solved, graph.root, &initial);
  }

  SolveState state;
  for (int c = 0; c < n; ++c) {
    CameraBlock block;
    block.intrinsics = IntrinsicsBlock(nominal[c]);
    // Distortion unknown: start from none (the nominal lens' distortion is kept if given).
    block.pose = PoseBlock(initial[c].cam_from_world());
    state.cameras.push_back(block);
  }
  InitialiseWandPoses(in.wand, initial, solved, &in.selected, &state);

  SolveScope scope;
  scope.cameras = solved;
  scope.gauge_camera = graph.root;
  const StagedResult staged =
      SolveStaged(in.wand, &in.selected, scope, names, nominal, options, &state, progress);

  WandCalibrationResult result;
  result.cameras = Finalise(state, solved, names, nominal);
  WandCalibrationReport& report = result.report;
  report.warnings = in.warnings;
  report.frames_total = in.frames_total;
  for (size_t f = 0; f < in.selected.size(); ++f) {
    report.frames_used += FrameInScope(in.selected, f, scope) ? 1 : 0;
  }
  report.outlier_views = staged.outlier_views;
  report.solver_summary = SummaryLine(staged.final_summary, staged.iterations);
  FillReport(in.wand, in.all, in.selected, state, result.cameras, solved, names, options, &report);
  if (!staged.final_summary.IsSolutionUsable()) {
    report.warnings.push_back("bundle adjustment did not give a usable solution: " +
                              staged.final_summary.message);
  }
  report.solve_seconds = SecondsSince(start);
  return result;
}

StatusOr<WandCalibrationResult> CalibrateFromWandPairwise(std::span<const WandSample> samples,
                                                          const CalibrationTarget& wand,
                                                          const std::vector<std::string>& names,
                                                          const std::vector<Intrinsics>& nominal,
                                                          const WandCalibrationOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (Status s = CheckInputs(wand, names, nominal, options); !s.ok()) return s;
  PreparedInput in = PrepareInput(samples, wand, names, nominal, options);
  const int n = static_cast<int>(names.size());
  const CameraGraph graph = BuildCameraGraph(in.wand, in.selected, in.solvable, nominal, options);
  const std::vector<bool> solved = SolvedFromGraph(graph, in.solvable, names, &in.warnings);
  if (std::count(solved.begin(), solved.end(), true) < 2) {
    return Status::Error("wand calibration: no two cameras share enough wand frames (need " +
                         std::to_string(options.min_pair_frames) + " per pair)");
  }
  DropUnsolvedViews(solved, &in.selected);
  DropUnsolvedViews(solved, &in.all);

  // Each tree edge on its own: parent at the origin, child from the essential matrix, then the
  // same staged refinement restricted to the two cameras.
  SolveState final_state;
  final_state.cameras.resize(n);
  for (int c = 0; c < n; ++c) final_state.cameras[c].intrinsics = IntrinsicsBlock(nominal[c]);
  std::vector<bool> lens_set(n, false);
  std::vector<Rigid3d> cam_from_world(n);
  int outliers = 0, iterations = 0;
  ceres::Solver::Summary last;
  for (const TreeEdge& e : graph.edges) {
    std::vector<WandFrame> frames = in.selected;
    std::vector<CameraModel> pair_models;
    std::vector<bool> pair(n, false);
    pair[e.parent] = pair[e.child] = true;
    for (int c = 0; c < n; ++c) pair_models.emplace_back(names[c], nominal[c], Rigid3d());
    pair_models[e.child].set_cam_from_world(e.child_from_parent);
    SolveState state;
    for (int c = 0; c < n; ++c) {
      CameraBlock block;
      block.intrinsics = IntrinsicsBlock(nominal[c]);
      block.pose = PoseBlock(pair_models[c].cam_from_world());
      state.cameras.push_back(block);
    }
    for (WandFrame& f : frames) {
      for (Obs& v : f.views) v.inlier = v.inlier && pair[v.camera];
    }
    InitialiseWandPoses(in.wand, pair_models, pair, &frames, &state);
    SolveScope scope;
    scope.cameras = pair;
    scope.gauge_camera = e.parent;
    const StagedResult staged =
        SolveStaged(in.wand, &frames, scope, names, nominal, options, &state, {});
    outliers += staged.outlier_views;
    iterations += staged.iterations;
    last = staged.final_summary;
    const Rigid3d child_from_parent = PoseFromBlock(state.cameras[e.child].pose);
    cam_from_world[e.child] = child_from_parent * cam_from_world[e.parent];
    final_state.cameras[e.child].intrinsics = state.cameras[e.child].intrinsics;
    lens_set[e.child] = true;
    if (!lens_set[e.parent]) {  // The root's lens comes from its first pair.
      final_state.cameras[e.parent].intrinsics = state.cameras[e.parent].intrinsics;
      lens_set[e.parent] = true;
    }
  }
  for (int c = 0; c < n; ++c) final_state.cameras[c].pose = PoseBlock(cam_from_world[c]);

  WandCalibrationResult result;
  result.cameras = Finalise(final_state, solved, names, nominal);
  // The report needs wand poses against the chained cameras: fit them with the cameras fixed,
  // strays judged against the chained rig as the global solve judges them.
  const int rig_outliers = FitWandsWithFixedCameras(in.wand, result.cameras, solved, options,
                                                    &in.selected, &final_state);
  WandCalibrationReport& report = result.report;
  report.warnings = in.warnings;
  report.frames_total = in.frames_total;
  report.frames_used = static_cast<int>(in.selected.size());
  report.outlier_views = rig_outliers;
  report.solver_summary = SummaryLine(last, iterations) + "; " + std::to_string(outliers) +
                          " outlier views dropped within the pairs";
  FillReport(in.wand, in.all, in.selected, final_state, result.cameras, solved, names, options,
             &report);
  report.solve_seconds = SecondsSince(start);
  return result;
}

WandCoverage::WandCoverage(std::vector<std::string> names, std::vector<Intrinsics> nominal,
                           int cols, int rows)
    : names_(std::move(names)),
      nominal_(std::move(nominal)),
      cols_(std::max(1, cols)),
      rows_(std::max(1, rows)),
      cells_(nominal_.size(), std::vector<int>(static_cast<size_t>(cols_ * rows_), 0)),
      views_(nominal_.size(), 0) {}

void WandCoverage::Add(const WandSample& sample) {
  for (const WandView& view : sample.views) {
    if (view.camera < 0 || view.camera >= static_cast<int>(nominal_.size())) continue;
    const Intrinsics& in = nominal_[view.camera];
    if (in.width <= 0 || in.height <= 0) continue;
    ++views_[view.camera];
    for (const Eigen::Vector2d& p : view.pixels_px) {
      if (p.allFinite()) ++cells_[view.camera][CellOf(in, cols_, rows_, p)];
    }
  }
}

int WandCoverage::Views(int camera) const {
  if (camera < 0 || camera >= static_cast<int>(views_.size())) return 0;
  return views_[camera];
}

double WandCoverage::Coverage(int camera) const {
  if (camera < 0 || camera >= static_cast<int>(cells_.size())) return 0.0;
  const auto& cells = cells_[camera];
  return static_cast<double>(
             std::count_if(cells.begin(), cells.end(), [](int v) { return v > 0; })) /
         static_cast<double>(cells.size());
}

std::string WandCoverage::Line() const {
  std::string line;
  for (size_t c = 0; c < views_.size(); ++c) {
    if (c > 0) line += " | ";
    line += (c < names_.size() ? names_[c] : "cam?") + " " + std::to_string(views_[c]) + " " +
            Percent(Coverage(static_cast<int>(c)));
  }
  return line;
}

}  // namespace mocap::triangulation
