// SPDX-License-Identifier: Apache-2.0
// Procedural motion clips for the simulated performer: smooth functions of time giving a body
// pose (root pose, joint rotations, hip shift) with the feet on the floor (world z = 0).
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "firmware_sim/body.h"

namespace mocap::sim {

// Half width (mm) of the square floor area, centred on the world origin, that every clip stays
// inside (the performer's whole body, not just the pelvis).
inline constexpr double kPerformerAreaHalfWidthMm = 1200.0;

class MotionClip {
 public:
  virtual ~MotionClip() = default;
  virtual std::string name() const = 0;

  // The pose at time t (seconds from the start of the clip; any t >= 0). The root height is
  // adjusted so that the lowest point of the foot capsules touches the floor.
  BodyPose PoseAt(double t_seconds) const;

  const Body& body() const { return body_; }

 protected:
  explicit MotionClip(const Body& body) : body_(body) {}
  // The pose with the pelvis at its nominal height; PoseAt() then places the feet on the floor.
  virtual BodyPose RawPoseAt(double t_seconds) const = 0;

 private:
  const Body& body_;
};

// The available clips: static, walk, grand_battement, arabesque, pirouette.
//  - static: standing still with the arms slightly away from the body (the static trial), a
//    sway below 2 mm.
//  - walk: walking a circle of radius 700 mm around the origin at 0.7 m/s.
//  - grand_battement: a straight leg swept up to about 165 degrees in front and down, alternating
//    legs every 2 s; as the leg rises the hip joint centre moves up to 6 mm from its nominal
//    place (seed-method.md, "The hip").
//  - arabesque: on the left leg, the right leg raised behind to about 90 degrees, arms
//    extended, every 3 s.
//  - pirouette: en dehors turns on the right leg in releve, left foot in passe, one revolution
//    per 2.5 s cycle.
const std::vector<std::string>& MotionClipNames();

// Creates a clip by name; an unknown name gives an error listing the known ones.
StatusOr<std::unique_ptr<MotionClip>> MakeMotionClip(std::string_view name,
                                                     const Body& body = Body::Default());

}  // namespace mocap::sim
