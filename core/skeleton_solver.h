// SPDX-License-Identifier: Apache-2.0
// The seed's skeleton solver: FK segments straight from their markers, two-bone IK legs and arms
// from the ankle / wrist up to the hip / shoulder capsule with fixed bone lengths, per frame
// (seed-method.md, "Skeleton model" and "The hip").
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/marker_take.h"
#include "core/rigid3d.h"
#include "core/skeleton_template.h"
#include "core/status.h"

namespace mocap {

// One frame of a solved skeleton. Sized once by the solver; solving frame after frame reuses it.
struct SkeletonPose {
  int64_t frame = -1;  // Sample row of the take (0-based).
  struct Segment {
    // The segment frame in the world (origin: the joint centre unless the template says
    // otherwise). Meaningful only when `valid`.
    Rigid3d world_from_segment;
    // The local rotation parent_from_segment (the root: world_from_root), what the Euler angles
    // of an FK channel decompose; meaningful only when `local_valid` (this segment and its parent
    // both valid).
    Eigen::Quaterniond parent_from_segment = Eigen::Quaterniond::Identity();
    Eigen::Vector3d joint_mm = Eigen::Vector3d::Zero();  // The proximal joint centre, world.
    bool valid = false;
    bool local_valid = false;
    std::string message;  // Why not valid: names the segment and the missing marker.
  };
  std::vector<Segment> segments;  // Template order.
  struct Chain {
    bool valid = false;
    // The end effector (hip, shoulder) as solved, and its target: the joint capsule (kCapsule,
    // following the end segment's parent) or the template's joint expression (kFixed).
    Eigen::Vector3d end_mm = Eigen::Vector3d::Zero();
    Eigen::Vector3d target_mm = Eigen::Vector3d::Zero();
    Eigen::Vector3d middle_mm = Eigen::Vector3d::Zero();  // The knee / elbow.
    // kCapsule: |end - target|, the seed's restoring pull of the ligaments. 0 while the target
    // is within reach of the fixed bones; otherwise how far the end effector stopped short (leg
    // straight) or, with the target closer to the root than the bones can fold, how far it stays
    // out. kFixed (the conventional pinned hip): the end is the target, and the residual is how
    // far the root (ankle) is from where the pinned bones can reach, the same distance seen from
    // the other end of the chain.
    double residual_mm = 0;
    bool straight = false;  // Target out of reach: the chain is stretched along the line.
    std::string message;    // Why not valid.
  };
  std::vector<Chain> chains;  // Template order of ik_chains().
  int num_valid_segments = 0;
};

// What every skeleton solver does: one frame of labeled markers in, one SkeletonPose out. The
// seed's solver (below) and the global least-squares fit (triangulation/skeleton_fit.h) both
// implement it, so the exports, the comparison and the skeleton gap fill take either.
class SkeletonSolver {
 public:
  virtual ~SkeletonSolver() = default;
  // Solves frame `frame` (0-based row) of `take` into `pose` (sized by the solver when it is
  // not). Missing markers make segments invalid, with a message naming the marker; that is not
  // an error. Errors: `pose` null, frame out of range.
  virtual Status Solve(const MarkerTake& take, int64_t frame, SkeletonPose* pose) = 0;
  // A pose sized for this skeleton.
  virtual SkeletonPose MakePose() const = 0;
  // Forgets the take bound last and all that is carried from frame to frame (the previous
  // pose, bend directions): the next Solve starts afresh. A solver rebinds by itself when a take
  // at another address comes in; call this before solving a different take that may sit where
  // the last one did (a take rebuilt in place). SolveTake calls it.
  virtual void Reset() = 0;
  virtual const SkeletonTemplate& skeleton() const = 0;
  virtual const SubjectCalibration& calibration() const = 0;
  // "seed", "optimize": what the command line calls it.
  virtual const char* name() const = 0;
};

// The seed's solver over a template and a subject calibration (the static trial):
// - FK segments (spine, neck, head, clavicles, hands, feet): joint centre and frame from the
//   template's marker arithmetic (SkeletonEvaluator).
// - IK chains (legs, arms), each two bones long (end segment, middle segment, root): the root
//   joint (ankle / wrist) comes from its markers, the end effector (hip / shoulder) is aimed at
//   the target and the middle joint (knee / elbow) bends in the plane of root, target and the
//   chain's pole (template `pole`; if that is missing, the evaluated middle joint; if that is
//   missing too, the previous frame's bend direction). Bone lengths are the calibration's and
//   are held exactly: a target beyond reach leaves the chain straight along the root-target
//   line, short of the target by the residual (seed-method.md, "The hip"). An IK segment's
//   orientation is its marker frame turned by the smallest rotation that lays its calibrated
//   bone vector along the solved bone, so the twist still comes from its markers.
// Analytic two-bone IK (law of cosines), no iteration: a frame costs one template evaluation.
class SeedSkeletonSolver final : public SkeletonSolver {
 public:
  // Errors: the calibration does not fit the template (a segment or capsule missing, a chain
  // that is not two bones long, a zero bone length); the message names the segment or chain.
  static StatusOr<std::unique_ptr<SeedSkeletonSolver>> Create(
      const SkeletonTemplate& skeleton, const SubjectCalibration& calibration);

  SeedSkeletonSolver(const SeedSkeletonSolver&) = delete;
  SeedSkeletonSolver& operator=(const SeedSkeletonSolver&) = delete;

  // Solves frame `frame` (0-based row) of `take`. Labels are bound to the template on the first
  // call with a take and again whenever a different take (address or label count) comes in.
  // Missing markers make the segments that need them invalid (pose->segments[i].message names
  // the marker) and the rest is still solved; that is not an error. Errors: `pose` null, frame
  // out of range. After the first frame no allocation happens while every segment is valid.
  Status Solve(const MarkerTake& take, int64_t frame, SkeletonPose* pose) override;

  // A pose sized for this skeleton (Solve also sizes one that is not).
  SkeletonPose MakePose() const override;
  void Reset() override {
    bound_take_ = nullptr;
    bound_labels_ = 0;
  }

  const SkeletonTemplate& skeleton() const override { return skeleton_; }
  const SubjectCalibration& calibration() const override { return calibration_; }
  const char* name() const override { return "seed"; }
  // Fixed bone lengths of chain c: end joint to middle joint (thigh), middle to root (shank).
  double UpperBoneMm(int chain) const { return chains_[static_cast<size_t>(chain)].upper_mm; }
  double LowerBoneMm(int chain) const { return chains_[static_cast<size_t>(chain)].lower_mm; }

 private:
  SeedSkeletonSolver(const SkeletonTemplate& skeleton, const SubjectCalibration& calibration);

  struct ChainSetup {
    int end = -1, middle = -1, root = -1;  // Segment indices.
    int target_frame = -1;                 // The end segment's parent (capsule frame).
    Eigen::Vector3d capsule_in_parent_mm = Eigen::Vector3d::Zero();
    double upper_mm = 0, lower_mm = 0;
    // Calibrated bone vectors in their segment frames: middle joint in the end segment, root
    // joint in the middle segment (static trial).
    Eigen::Vector3d upper_in_end = Eigen::Vector3d::Zero();
    Eigen::Vector3d lower_in_middle = Eigen::Vector3d::Zero();
    // Unit bend direction of the previous frame, in the target frame's segment (the pelvis)
    // when that was solved, else in the world; 0: none.
    Eigen::Vector3d last_bend = Eigen::Vector3d::Zero();
    bool last_bend_in_body = false;
  };
  struct SegmentSetup {
    int chain = -1;  // IK chain that drives it (end or middle), -1 for FK.
    // Frame origin minus joint centre, in the segment frame (static trial), for IK segments
    // whose frame origin is not the joint.
    Eigen::Vector3d origin_from_joint_in_segment = Eigen::Vector3d::Zero();
  };

  void SolveFk(int segment, SkeletonPose* pose);
  void SolveChain(int chain, SkeletonPose* pose);
  // Sets an IK segment from its solved joint and bone direction (unit, world).
  void PlaceIkSegment(int segment, const Eigen::Vector3d& joint_mm,
                      const Eigen::Vector3d& bone_in_segment, const Eigen::Vector3d& bone_direction,
                      SkeletonPose* pose);

  SkeletonTemplate skeleton_;
  SubjectCalibration calibration_;
  SkeletonEvaluator evaluator_;
  std::vector<ChainSetup> chains_;
  std::vector<SegmentSetup> segment_setup_;
  const MarkerTake* bound_take_ = nullptr;
  size_t bound_labels_ = 0;
};

}  // namespace mocap
