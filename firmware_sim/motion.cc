// SPDX-License-Identifier: Apache-2.0
// The procedural motion clips: sums of sinusoids and smoothsteps so every joint angle is smooth.
#include "firmware_sim/motion.h"

#include <algorithm>
#include <cmath>

namespace mocap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kPelvisHeightMm = 930.0;  // Nominal: thigh + shank + ankle height.

Eigen::Quaterniond Rx(double deg) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, Eigen::Vector3d::UnitX()));
}
Eigen::Quaterniond Ry(double deg) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, Eigen::Vector3d::UnitY()));
}
Eigen::Quaterniond Rz(double deg) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, Eigen::Vector3d::UnitZ()));
}

// Smoothstep on [0, 1] (C1), clamped outside.
double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// 0 -> 1 over `ramp` seconds from 0, hold, 1 -> 0 over `ramp` seconds ending at `length`.
double Plateau(double tau, double ramp, double length) {
  return SmoothStep(tau / ramp) * SmoothStep((length - tau) / ramp);
}

// Sign convention used below, in the segment frames of core/marker_set.h (X forward, Y left,
// Z up): a leg or arm hanging along -Z swings forward under Ry(-a) (flexion), backward under
// Ry(+a) (extension); the left limb moves out to the side under Rx(+a), the right under Rx(-a).
// Knee flexion is Ry(+a) (shank back), plantar flexion of the foot is Ry(+a) (toes down).

// Arms slightly away from the body (bras bas / A pose), elbows soft.
void LowArms(BodyPose* pose) {
  pose->local_rotation[kLUpperArm] = Rx(12.0);
  pose->local_rotation[kRUpperArm] = Rx(-12.0);
  pose->local_rotation[kLForearm] = Ry(-8.0);
  pose->local_rotation[kRForearm] = Ry(-8.0);
}

class StaticClip final : public MotionClip {
 public:
  explicit StaticClip(const Body& body) : MotionClip(body) {}
  std::string name() const override { return "static"; }

 protected:
  BodyPose RawPoseAt(double t) const override {
    BodyPose pose;
    // Postural sway well below 2 mm.
    pose.world_from_pelvis.translation =
        Eigen::Vector3d(0.8 * std::sin(2 * kPi * 0.23 * t),
                        0.5 * std::sin(2 * kPi * 0.17 * t + 1.0), kPelvisHeightMm);
    LowArms(&pose);
    return pose;
  }
};

class WalkClip final : public MotionClip {
 public:
  explicit WalkClip(const Body& body) : MotionClip(body) {}
  std::string name() const override { return "walk"; }

 protected:
  BodyPose RawPoseAt(double t) const override {
    constexpr double kRadiusMm = 700.0;
    constexpr double kSpeedMmPerS = 700.0;
    constexpr double kStrideHz = 0.9;
    const double around = kSpeedMmPerS / kRadiusMm * t;  // Angle on the circle (rad).
    const double phase = 2 * kPi * kStrideHz * t;
    BodyPose pose;
    const double heading = around + kPi / 2.0;  // Counter-clockwise: face along the tangent.
    const double pelvis_yaw_deg = 4.0 * std::sin(phase);
    pose.world_from_pelvis =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ())) *
                    Rz(pelvis_yaw_deg),
                Eigen::Vector3d(kRadiusMm * std::cos(around), kRadiusMm * std::sin(around),
                                kPelvisHeightMm));
    pose.local_rotation[kSpine1] = Rz(-0.6 * pelvis_yaw_deg);
    pose.local_rotation[kSpine3] = Rz(-0.4 * pelvis_yaw_deg);
    for (int side = 0; side < 2; ++side) {
      // Left leg flexes forward while sin(phase) > 0; the right leg is half a cycle behind.
      const double p = phase + (side == 0 ? 0.0 : kPi);
      const double hip_flex = 25.0 * std::sin(p);
      const double swing = std::pow(0.5 + 0.5 * std::cos(p), 4.0);  // Peaks mid-swing.
      pose.local_rotation[static_cast<size_t>(kLThigh + side)] = Ry(-hip_flex);
      pose.local_rotation[static_cast<size_t>(kLShank + side)] = Ry(5.0 + 55.0 * swing);
      pose.local_rotation[static_cast<size_t>(kLFoot + side)] = Ry(-10.0 * swing);
      // Arms swing against the legs.
      const double arm_sign = side == 0 ? 1.0 : -1.0;
      pose.local_rotation[static_cast<size_t>(kLUpperArm + side)] =
          Rx(arm_sign * 10.0) * Ry(18.0 * std::sin(p));
      pose.local_rotation[static_cast<size_t>(kLForearm + side)] = Ry(-15.0);
    }
    return pose;
  }
};

class GrandBattementClip final : public MotionClip {
 public:
  explicit GrandBattementClip(const Body& body) : MotionClip(body) {}
  std::string name() const override { return "grand_battement"; }

  static constexpr double kCycleS = 2.0;      // One battement per cycle, legs alternate.
  static constexpr double kSweepS = 1.4;      // Up and down within the cycle.
  static constexpr double kPeakDeg = 165.0;   // Thigh elevation from hanging, at the peak.
  static constexpr double kHipShiftMm = 6.0;  // Hip centre displacement at the peak.

 protected:
  BodyPose RawPoseAt(double t) const override {
    const int64_t cycle = static_cast<int64_t>(std::floor(t / kCycleS));
    const double tau = t - static_cast<double>(cycle) * kCycleS;
    const int working = (cycle % 2 == 0) ? 0 : 1;  // 0 left, 1 right.
    const double lift =
        tau < kSweepS ? std::pow(std::sin(kPi * tau / kSweepS), 2.0) : 0.0;  // 0..1, smooth.
    BodyPose pose;
    pose.world_from_pelvis.translation = Eigen::Vector3d(0, 0, kPelvisHeightMm);
    // The pelvis tucks under (posterior tilt) as the leg passes 90 degrees; the spine and the
    // standing hip compensate so the trunk stays upright and the standing leg vertical.
    const double tilt_deg = 10.0 * lift;
    pose.world_from_pelvis.rotation = Ry(-tilt_deg);
    pose.local_rotation[kSpine1] = Ry(0.5 * tilt_deg);
    pose.local_rotation[kSpine2] = Ry(0.5 * tilt_deg);
    const size_t thigh = static_cast<size_t>(kLThigh + working);
    const size_t standing_thigh = static_cast<size_t>(kLThigh + 1 - working);
    pose.local_rotation[thigh] = Ry(-(kPeakDeg * lift - tilt_deg));
    pose.local_rotation[standing_thigh] = Ry(tilt_deg);
    pose.local_rotation[static_cast<size_t>(kLFoot + working)] = Ry(40.0 * lift * lift);
    // seed-method.md, "The hip": the dancer reaches 180 degrees by shifting the hip joint a
    // little (up, forward and out) from its usual place; the bone lengths stay the same.
    const double side_sign = working == 0 ? 1.0 : -1.0;
    pose.joint_shift_in_parent_mm[thigh] =
        Eigen::Vector3d(0.35, 0.45 * side_sign, 0.82).normalized() * kHipShiftMm *
        std::pow(lift, 1.5);
    // Arms in second position.
    pose.local_rotation[kLUpperArm] = Rx(80.0);
    pose.local_rotation[kRUpperArm] = Rx(-80.0);
    pose.local_rotation[kLForearm] = Ry(-12.0);
    pose.local_rotation[kRForearm] = Ry(-12.0);
    return pose;
  }
};

class ArabesqueClip final : public MotionClip {
 public:
  explicit ArabesqueClip(const Body& body) : MotionClip(body) {}
  std::string name() const override { return "arabesque"; }

 protected:
  BodyPose RawPoseAt(double t) const override {
    constexpr double kCycleS = 3.0;
    const double tau = std::fmod(t, kCycleS);
    const double b = Plateau(tau, 0.9, kCycleS);
    BodyPose pose;
    LowArms(&pose);
    pose.world_from_pelvis.translation = Eigen::Vector3d(0, 0, kPelvisHeightMm);
    // The pelvis tips forward as the right leg rises behind; the left (standing) hip and the
    // back (arched) compensate.
    const double tilt_deg = 20.0 * b;
    pose.world_from_pelvis.rotation = Ry(tilt_deg);
    pose.local_rotation[kLThigh] = Ry(-tilt_deg);
    pose.local_rotation[kRThigh] = Ry(70.0 * b) * Rz(-20.0 * b);  // Behind, turned out.
    pose.local_rotation[kRFoot] = Ry(45.0 * b * b);
    for (int s = kSpine1; s <= kSpine5; ++s)
      pose.local_rotation[static_cast<size_t>(s)] = Ry(-3.0 * b);
    pose.local_rotation[kHead] = Ry(-8.0 * b);
    pose.local_rotation[kLUpperArm] = Rx(12.0 * (1.0 - b) + 5.0 * b) * Ry(-95.0 * b);
    pose.local_rotation[kRUpperArm] = Rx(-12.0 - 63.0 * b);
    return pose;
  }
};

class PirouetteClip final : public MotionClip {
 public:
  explicit PirouetteClip(const Body& body) : MotionClip(body) {}
  std::string name() const override { return "pirouette"; }

 protected:
  BodyPose RawPoseAt(double t) const override {
    constexpr double kCycleS = 2.5;
    const int64_t cycle = static_cast<int64_t>(std::floor(t / kCycleS));
    const double tau = t - static_cast<double>(cycle) * kCycleS;
    const double b = Plateau(tau, 0.35, kCycleS);
    // One revolution while up on the right leg; turns accumulate over cycles.
    const double turns = static_cast<double>(cycle) + SmoothStep((tau - 0.45) / 1.6);
    const Eigen::Quaterniond yaw(Eigen::AngleAxisd(2 * kPi * turns, Eigen::Vector3d::UnitZ()));
    BodyPose pose;
    LowArms(&pose);
    // Weight over the right leg: the right hip is above the turning axis (the world origin).
    pose.world_from_pelvis = Rigid3d(
        yaw, yaw * Eigen::Vector3d(0, 85.0 * b, 0) + Eigen::Vector3d(0, 0, kPelvisHeightMm));
    pose.local_rotation[kRFoot] = Ry(40.0 * b);  // Releve (demi-pointe).
    pose.local_rotation[kLThigh] = Rz(40.0 * b) * Rx(20.0 * b) * Ry(-80.0 * b);  // Passe.
    pose.local_rotation[kLShank] = Ry(130.0 * b);
    pose.local_rotation[kLFoot] = Ry(50.0 * b * b);
    // Arms rounded in front (first position).
    pose.local_rotation[kLUpperArm] = Rx(12.0 + 8.0 * b) * Ry(-60.0 * b);
    pose.local_rotation[kRUpperArm] = Rx(-12.0 - 8.0 * b) * Ry(-60.0 * b);
    pose.local_rotation[kLForearm] = Rz(-50.0 * b) * Ry(-(8.0 + 50.0 * b));
    pose.local_rotation[kRForearm] = Rz(50.0 * b) * Ry(-(8.0 + 50.0 * b));
    return pose;
  }
};

}  // namespace

BodyPose MotionClip::PoseAt(double t_seconds) const {
  BodyPose pose = RawPoseAt(std::max(0.0, t_seconds));
  std::array<Rigid3d, kNumSegments> world_from_segment;
  body_.ForwardKinematics(pose, &world_from_segment);
  pose.world_from_pelvis.translation.z() -= body_.LowestFootPointZ(world_from_segment);
  return pose;
}

const std::vector<std::string>& MotionClipNames() {
  static const std::vector<std::string> names = {"static", "walk", "grand_battement", "arabesque",
                                                 "pirouette"};
  return names;
}

StatusOr<std::unique_ptr<MotionClip>> MakeMotionClip(std::string_view name, const Body& body) {
  if (name == "static") return std::unique_ptr<MotionClip>(new StaticClip(body));
  if (name == "walk") return std::unique_ptr<MotionClip>(new WalkClip(body));
  if (name == "grand_battement") return std::unique_ptr<MotionClip>(new GrandBattementClip(body));
  if (name == "arabesque") return std::unique_ptr<MotionClip>(new ArabesqueClip(body));
  if (name == "pirouette") return std::unique_ptr<MotionClip>(new PirouetteClip(body));
  std::string known;
  for (const std::string& n : MotionClipNames()) known += (known.empty() ? "" : ", ") + n;
  return Status::Error("unknown motion '" + std::string(name) + "' (known: " + known + ")");
}

}  // namespace mocap::sim
