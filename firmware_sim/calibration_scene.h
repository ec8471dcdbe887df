// SPDX-License-Identifier: Apache-2.0
// Calibration scenes of the simulated studio: the scene names, and the wand wave (an operator
// sweeping a wand through the capture volume) as smooth seeded functions of time.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/calibration_target.h"
#include "core/rigid3d.h"
#include "firmware_sim/body.h"

namespace mocap::sim {

// The scenes a SimWorld can hold (SimWorldOptions::scene):
//  - "performer": the dancer of the motion clip wearing the marker set (the default);
//  - "wand_wave": an operator (the Body, wearing no markers: its capsules only occlude) walks
//    through the volume sweeping a wand; the wand's markers are the scene's markers;
//  - "floor_frame": the L-frame lies on the floor at the world origin and axes (its target
//    frame is the world frame), static, with nobody in the volume (the operator has left it:
//    nothing occludes the frame).
inline constexpr char kScenePerformer[] = "performer";
inline constexpr char kSceneWandWave[] = "wand_wave";
inline constexpr char kSceneFloorFrame[] = "floor_frame";
const std::vector<std::string>& SceneNames();

// Extent of the wand wave: the wand centre stays within kWandWaveRadiusMm of the volume's
// vertical axis (x = y = 0): from the middle of the volume out to within about 1.5 m of the
// cameras of the default ring (4 m), as an operator walks out towards each camera to fill the
// edges of its view (a +-1.5 m box leaves the outer quarter of every image empty), and sweeps
// heights kWandWaveMinHeightMm .. kWandWaveMaxHeightMm (the centre is lifted further only
// when a tilted wand would otherwise bring a marker closer than kWandMinMarkerHeightMm to the
// floor). Its speed stays below kWandWaveMaxSpeedMmPerS.
inline constexpr double kWandWaveRadiusMm = 2500.0;
inline constexpr double kWandWaveMinHeightMm = 150.0;
inline constexpr double kWandWaveMaxHeightMm = 2200.0;
inline constexpr double kWandMinMarkerHeightMm = 30.0;
inline constexpr double kWandWaveMaxSpeedMmPerS = 2000.0;
// The operator holds the wand by a handle this long, along the target's -Z axis from the wand
// centre (perpendicular to a linear wand and to the plane of a T-wand).
inline constexpr double kWandHandleMm = 150.0;

// A wand wave: where the wand is at any time t >= 0 and how the operator holding it stands.
//
// The wand centre (the centre of the bounding box of the wand's markers, in the target frame)
// follows sums of sinusoids: horizontally a slow excursion from the middle of the volume out
// towards its rim and back while turning about the middle, plus a faster swing; vertically a
// sweep from near the floor to overhead; so over a 60 s take it covers the volume.
// The wand's orientation turns continuously: its axis (target +X) circles in azimuth while its
// elevation swings through vertical both ways and it rolls about itself, so over a take it
// points in every direction (now and then straight at each camera), tilted, vertical and
// horizontal. Frequencies, amplitudes and phases are drawn from the seed: the same seed gives
// the same wave, every seed a different one. Every function is smooth (C-infinity) in t.
//
// The operator faces the wand from 0.1 .. 0.4 m behind the handle, the heading drifting
// slowly, and reaches for the handle with the right arm (two-link inverse kinematics), bending
// down and squatting when the wand is low, up on the toes when it is overhead. Out of reach
// (the handle below about 0.25 m or above about 2.15 m: about 12 % of the frames) the hand stops
// just short of it, at most about 0.2 m. The wand is not kept out of the operator's body: a
// marker touches a capsule in about 5 % of the frames (it is then hidden, as by occlusion).
class WandWave {
 public:
  // `wand` is copied; any rigid target works (a linear wand or a T-wand).
  WandWave(const CalibrationTarget& wand, uint64_t seed, const Body& body = Body::Default());

  const CalibrationTarget& wand() const { return wand_; }
  // The wand centre in the target frame (mm): the centre of its markers' bounding box.
  const Eigen::Vector3d& center_in_wand_mm() const { return center_in_wand_mm_; }

  // Pose of the wand (target frame -> world) at time t (seconds, clamped at 0).
  Rigid3d WorldFromWandAt(double t_seconds) const;
  // The wand's marker centres in the world at time t (target marker order, mm); resizes
  // `markers_world_mm`, allocating only when it grows.
  void MarkersAt(double t_seconds, std::vector<Eigen::Vector3d>* markers_world_mm) const;
  // The handle point the operator holds, in the world (mm).
  Eigen::Vector3d HandleInWorldAt(double t_seconds) const;
  // The operator's pose at time t, feet on the floor.
  BodyPose OperatorPoseAt(double t_seconds) const;

 private:
  struct Wave {
    double amplitude = 0.0;
    double omega = 0.0;  // rad/s
    double phase = 0.0;  // rad
    double At(double t) const;
  };

  // The wand centre before the lift that keeps markers off the floor, and the rotation.
  Eigen::Vector3d RawCenterAt(double t) const;
  Eigen::Quaterniond RotationAt(double t) const;
  double HeadingAt(double t) const;

  CalibrationTarget wand_;
  const Body& body_;
  Eigen::Vector3d center_in_wand_mm_ = Eigen::Vector3d::Zero();
  Wave radial_, x_fast_, y_fast_, z_sweep_, z_wobble_;
  double around0_ = 0.0, around_rate_ = 0.0;
  double azimuth0_ = 0.0, azimuth_rate_ = 0.0;
  Wave azimuth_swing_, elevation_a_, elevation_b_;
  double roll0_ = 0.0, roll_rate_ = 0.0;
  Wave roll_swing_;
  double heading0_ = 0.0, heading_rate_ = 0.0;
  Wave heading_swing_;
};

}  // namespace mocap::sim
