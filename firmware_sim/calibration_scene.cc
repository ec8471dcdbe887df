// SPDX-License-Identifier: Apache-2.0
// The wand wave: seeded sinusoid sums for the wand's path and turns, and the operator's pose
// (facing the wand, right arm reaching the handle by two-link inverse kinematics, squatting low).
#include "firmware_sim/calibration_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr uint64_t kWandWaveStream = 0x57414e44ull;  // "WAND"

// The wave's height sweep: centre and half range, so that it spans exactly min .. max height.
constexpr double kMidHeightMm = 0.5 * (kWandWaveMinHeightMm + kWandWaveMaxHeightMm);
constexpr double kHalfHeightMm = 0.5 * (kWandWaveMaxHeightMm - kWandWaveMinHeightMm);
// The horizontal sweep: a slow excursion out from the centre and back (distance 0 ..
// kSlowSweepMm) turning about the centre, plus a faster swing of +-kFastSwingMm per axis; the
// sum stays within kWandWaveRadiusMm of the centre.
constexpr double kFastSwingMm = 250.0;
constexpr double kSlowSweepMm = kWandWaveRadiusMm - std::numbers::sqrt2 * kFastSwingMm;
// Elevation of the wand's axis: peaks (near vertical) and how rounded the triangle wave is.
constexpr double kPeakElevationRad = 88.0 * kDeg;
constexpr double kElevationRounding = 0.97;
// Width of the soft lift that keeps a tilted wand's lowest marker off the floor (mm).
constexpr double kLiftSoftnessMm = 25.0;

// Operator geometry (Body::Default(), body.cc): upper arm 290 mm; forearm 250 mm plus the
// hand's grip point 100 mm along the hand; the nominal pelvis height.
constexpr double kUpperArmMm = 290.0;
constexpr double kForearmToGripMm = 350.0;
constexpr double kPelvisHeightMm = 930.0;
// Horizontal distance from the right shoulder to the handle; the operator steps closer when the
// wand goes low or overhead so the arm still reaches down or up.
constexpr double kReachDistanceMm = 420.0;
constexpr double kReachDistanceLowMm = 300.0;
constexpr double kReachDistanceOverheadMm = 120.0;
// The lowest height the hand reaches down to (mm); a handle below it is held from just above.
constexpr double kLowestGripMm = 120.0;

Eigen::Quaterniond AxisAngle(double radians, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(radians, axis));
}

// Smoothstep on [0, 1] (C1), clamped outside.
double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// Smooth max(0, x) with softness w (C-infinity, >= max(0, x)).
double SoftPlus(double x, double w) {
  const double u = x / w;
  return u > 0.0 ? x + w * std::log1p(std::exp(-u)) : w * std::log1p(std::exp(u));
}

// The rotation taking the limb from `world_from_base` (whose -Z is the limb's base direction)
// to point its -Z along `direction`, with the least turn: keeps the limb's twist continuous.
Eigen::Quaterniond PointLimb(const Eigen::Quaterniond& world_from_base,
                             const Eigen::Vector3d& direction) {
  const Eigen::Vector3d base = world_from_base * -Eigen::Vector3d::UnitZ();
  return Eigen::Quaterniond::FromTwoVectors(base, direction) * world_from_base;
}

}  // namespace

const std::vector<std::string>& SceneNames() {
  static const std::vector<std::string> names = {kScenePerformer, kSceneWandWave, kSceneFloorFrame};
  return names;
}

double WandWave::Wave::At(double t) const { return amplitude * std::sin(omega * t + phase); }

WandWave::WandWave(const CalibrationTarget& wand, uint64_t seed, const Body& body)
    : wand_(wand), body_(body) {
  if (!wand_.markers.empty()) {
    Eigen::Vector3d lo = wand_.markers.front().position_in_target_mm;
    Eigen::Vector3d hi = lo;
    for (const TargetMarker& m : wand_.markers) {
      lo = lo.cwiseMin(m.position_in_target_mm);
      hi = hi.cwiseMax(m.position_in_target_mm);
    }
    center_in_wand_mm_ = 0.5 * (lo + hi);
  }
  SplitMix64 rng(HashKeys({seed, kWandWaveStream}));
  const auto hz = [&rng](double lo, double hi) { return kTwoPi * rng.Uniform(lo, hi); };
  const auto phase = [&rng]() { return rng.Uniform(0.0, kTwoPi); };
  const auto sign = [&rng]() { return rng.Uniform() < 0.5 ? -1.0 : 1.0; };
  // Speed bound: horizontally radial 2146 / 2 * 0.50 + around 2146 * 0.3 + swing 250 * 1.63
  // * sqrt(2) = 1.76 m/s, vertically 1025 * (0.75 + 0.5 * 0.38) = 0.96 m/s: |v| <= 2.0 m/s
  // before the small lift (the largest seen is well below: the peaks rarely align).
  radial_ = {1.0, hz(0.05, 0.08), phase()};
  around0_ = phase();
  around_rate_ = sign() * rng.Uniform(0.15, 0.3);
  x_fast_ = {kFastSwingMm, hz(0.18, 0.26), phase()};
  y_fast_ = {kFastSwingMm, hz(0.18, 0.26), phase()};
  // Height: a sine of phase-modulated argument, so each sweep reaches exactly the floor and
  // the overhead limits while the sweeps' timing stays irregular.
  z_sweep_ = {kHalfHeightMm, hz(0.08, 0.12), phase()};
  z_wobble_ = {0.5, hz(0.03, 0.06), phase()};  // Phase modulation depth (rad).
  azimuth0_ = phase();
  azimuth_rate_ = sign() * rng.Uniform(0.5, 0.9);
  azimuth_swing_ = {0.8, hz(0.15, 0.25), phase()};
  // Elevation: a rounded triangle wave between about +-88 degrees (vertical both ways, through
  // horizontal at an even pace), of phase-modulated argument.
  elevation_a_ = {1.0, hz(0.06, 0.10), phase()};
  elevation_b_ = {0.6, hz(0.02, 0.05), phase()};  // Phase modulation depth (rad).
  roll0_ = phase();
  roll_rate_ = sign() * rng.Uniform(0.3, 0.6);
  roll_swing_ = {0.7, hz(0.1, 0.2), phase()};
  heading0_ = phase();
  heading_rate_ = sign() * rng.Uniform(0.12, 0.25);
  heading_swing_ = {0.6, hz(0.03, 0.06), phase()};
}

Eigen::Vector3d WandWave::RawCenterAt(double t) const {
  const double z_angle = z_sweep_.omega * t + z_sweep_.phase + z_wobble_.At(t);
  // Distance from the centre 0 .. kSlowSweepMm and back, smoothly (1 - cos).
  const double distance = 0.5 * kSlowSweepMm * (1.0 - std::cos(radial_.omega * t + radial_.phase));
  const double around = around0_ + around_rate_ * t;
  return Eigen::Vector3d(distance * std::cos(around) + x_fast_.At(t),
                         distance * std::sin(around) + y_fast_.At(t),
                         kMidHeightMm + kHalfHeightMm * std::sin(z_angle));
}

Eigen::Quaterniond WandWave::RotationAt(double t) const {
  const double azimuth = azimuth0_ + azimuth_rate_ * t + azimuth_swing_.At(t);
  // asin(k sin x) is a triangle wave rounded at its peaks (smooth for k < 1); scaled so its
  // peaks are kPeakElevationRad.
  const double elevation_angle = elevation_a_.omega * t + elevation_a_.phase + elevation_b_.At(t);
  const double elevation = kPeakElevationRad / std::asin(kElevationRounding) *
                           std::asin(kElevationRounding * std::sin(elevation_angle));
  const double roll = roll0_ + roll_rate_ * t + roll_swing_.At(t);
  // Target +X (the wand's axis) at the given azimuth and elevation, rolled about itself.
  return AxisAngle(azimuth, Eigen::Vector3d::UnitZ()) *
         AxisAngle(-elevation, Eigen::Vector3d::UnitY()) *
         AxisAngle(roll, Eigen::Vector3d::UnitX());
}

double WandWave::HeadingAt(double t) const {
  return heading0_ + heading_rate_ * t + heading_swing_.At(t);
}

Rigid3d WandWave::WorldFromWandAt(double t_seconds) const {
  const double t = std::max(0.0, t_seconds);
  const Eigen::Quaterniond rotation = RotationAt(t);
  Eigen::Vector3d center = RawCenterAt(t);
  // The operator lifts the wand rather than push a marker through the floor: the centre rises
  // by a soft max(0, needed) so the lowest marker stays above kWandMinMarkerHeightMm.
  double lowest_offset = 0.0;
  for (const TargetMarker& m : wand_.markers) {
    lowest_offset =
        std::min(lowest_offset, (rotation * (m.position_in_target_mm - center_in_wand_mm_)).z());
  }
  center.z() += SoftPlus(kWandMinMarkerHeightMm - lowest_offset - center.z(), kLiftSoftnessMm);
  return Rigid3d(rotation, center - rotation * center_in_wand_mm_);
}

void WandWave::MarkersAt(double t_seconds, std::vector<Eigen::Vector3d>* markers_world_mm) const {
  const Rigid3d world_from_wand = WorldFromWandAt(t_seconds);
  markers_world_mm->resize(wand_.markers.size());
  for (size_t m = 0; m < wand_.markers.size(); ++m) {
    (*markers_world_mm)[m] = world_from_wand * wand_.markers[m].position_in_target_mm;
  }
}

Eigen::Vector3d WandWave::HandleInWorldAt(double t_seconds) const {
  return WorldFromWandAt(t_seconds) *
         (center_in_wand_mm_ - kWandHandleMm * Eigen::Vector3d::UnitZ());
}

BodyPose WandWave::OperatorPoseAt(double t_seconds) const {
  const double t = std::max(0.0, t_seconds);
  Eigen::Vector3d grip = HandleInWorldAt(t);
  grip.z() = std::max(grip.z(), kLowestGripMm);
  const double heading = HeadingAt(t);
  const Eigen::Vector3d forward(std::cos(heading), std::sin(heading), 0.0);
  const Eigen::Vector3d left(-std::sin(heading), std::cos(heading), 0.0);

  // Squat for a low wand: hips and knees flex, the trunk bends forward, the feet stay flat.
  // For a wand overhead: up on the toes (releve).
  const double squat = SmoothStep((1100.0 - grip.z()) / 800.0);
  const double overhead = SmoothStep((grip.z() - 1500.0) / 600.0);
  const double lean_deg = 50.0 * squat;
  const double hip_deg = 70.0 * squat;
  const double knee_deg = 120.0 * squat;
  const double toes_deg = 35.0 * overhead;
  BodyPose pose;
  pose.world_from_pelvis.rotation = AxisAngle(heading, Eigen::Vector3d::UnitZ()) *
                                    AxisAngle(lean_deg * kDeg, Eigen::Vector3d::UnitY());
  pose.world_from_pelvis.translation = Eigen::Vector3d(0.0, 0.0, kPelvisHeightMm);
  for (int side = 0; side < 2; ++side) {
    const double splay_deg = side == 0 ? 6.0 : -6.0;  // Feet a little apart.
    pose.local_rotation[static_cast<size_t>(kLThigh + side)] =
        AxisAngle(splay_deg * kDeg, Eigen::Vector3d::UnitX()) *
        AxisAngle(-(hip_deg + lean_deg) * kDeg, Eigen::Vector3d::UnitY());
    pose.local_rotation[static_cast<size_t>(kLShank + side)] =
        AxisAngle(knee_deg * kDeg, Eigen::Vector3d::UnitY());
    pose.local_rotation[static_cast<size_t>(kLFoot + side)] =
        AxisAngle((hip_deg - knee_deg + toes_deg) * kDeg, Eigen::Vector3d::UnitY());
  }
  // The free (left) arm hangs a little away from the body.
  pose.local_rotation[kLUpperArm] = AxisAngle(12.0 * kDeg, Eigen::Vector3d::UnitX());
  pose.local_rotation[kLForearm] = AxisAngle(-15.0 * kDeg, Eigen::Vector3d::UnitY());

  // First pass with the right arm hanging: the feet's height and the shoulder's place relative
  // to the pelvis, which do not depend on where the pelvis stands.
  std::array<Rigid3d, kNumSegments> world_from_segment;
  body_.ForwardKinematics(pose, &world_from_segment);
  const double foot_z = body_.LowestFootPointZ(world_from_segment);
  const Eigen::Vector3d shoulder_from_pelvis =
      world_from_segment[kRUpperArm].translation - pose.world_from_pelvis.translation;
  // Stand so that the right shoulder is `reach` behind the handle (horizontally).
  const double reach = kReachDistanceMm + (kReachDistanceLowMm - kReachDistanceMm) * squat +
                       (kReachDistanceOverheadMm - kReachDistanceMm) * overhead;
  Eigen::Vector3d shoulder = grip - reach * forward;
  Eigen::Vector3d pelvis = shoulder - shoulder_from_pelvis;
  pelvis.z() = kPelvisHeightMm - foot_z;
  pose.world_from_pelvis.translation = pelvis;
  shoulder = pelvis + shoulder_from_pelvis;

  // Right arm: two-link inverse kinematics, shoulder -> elbow -> grip, the elbow bending down
  // and out to the right side (law of cosines for the shoulder angle).
  const Eigen::Vector3d to_grip = grip - shoulder;
  const double distance = std::max(to_grip.norm(), 1e-6);
  const Eigen::Vector3d along = to_grip / distance;
  const double reachable =
      std::clamp(distance, kForearmToGripMm - kUpperArmMm + 1.0, kUpperArmMm + kForearmToGripMm);
  const double cos_shoulder = std::clamp(
      (kUpperArmMm * kUpperArmMm + reachable * reachable - kForearmToGripMm * kForearmToGripMm) /
          (2.0 * kUpperArmMm * reachable),
      -1.0, 1.0);
  Eigen::Vector3d pole = -0.5 * left - Eigen::Vector3d::UnitZ();
  pole -= pole.dot(along) * along;
  if (pole.norm() < 1e-6) pole = -left - left.dot(along) * along;
  pole.normalize();
  const Eigen::Vector3d upper_dir =
      cos_shoulder * along + std::sqrt(1.0 - cos_shoulder * cos_shoulder) * pole;
  const Eigen::Vector3d elbow = shoulder + kUpperArmMm * upper_dir;
  Eigen::Vector3d fore_dir = (shoulder + reachable * along) - elbow;
  fore_dir.normalize();

  // World rotations, referred to the arm raised forward (so the least turn never passes
  // through the arm pointing straight back), then made local to each parent.
  const Eigen::Quaterniond world_from_clavicle = world_from_segment[kRClavicle].rotation;
  const Eigen::Quaterniond raised_forward =
      world_from_clavicle * AxisAngle(-90.0 * kDeg, Eigen::Vector3d::UnitY());
  const Eigen::Quaterniond world_from_upper = PointLimb(raised_forward, upper_dir);
  const Eigen::Quaterniond world_from_fore = PointLimb(world_from_upper, fore_dir);
  pose.local_rotation[kRUpperArm] =
      (world_from_clavicle.conjugate() * world_from_upper).normalized();
  pose.local_rotation[kRForearm] = (world_from_upper.conjugate() * world_from_fore).normalized();
  return pose;
}

}  // namespace mocap::sim
