// SPDX-License-Identifier: Apache-2.0
// Solved skeletons compared: against the simulator's truth (joint centres, joint rotations) and
// against each other (two templates on one take: the seed's ballet72 against the conventional
// superandre30), with the hip's behaviour and the marker residuals of each.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/marker_take.h"
#include "core/skeleton_export.h"
#include "core/skeleton_model.h"
#include "core/status.h"
#include "firmware_sim/truth_export.h"

namespace mocap::apps {

// The solver the command line names: "seed" (core/skeleton_solver.h) or "optimize"
// (triangulation/skeleton_fit.h); the error lists both.
StatusOr<std::unique_ptr<SkeletonSolver>> MakeSkeletonSolver(const std::string& name,
                                                             const SkeletonTemplate& skeleton,
                                                             const SubjectCalibration& calibration);

// A skeleton ready to solve takes of one subject: the template, its calibration on the static
// trial, the rigid model and the named solver.
struct SkeletonSubject {
  SkeletonTemplate skeleton;
  SubjectCalibration calibration;
  std::unique_ptr<SkeletonModel> model;
  std::unique_ptr<SkeletonSolver> solver;
};
// `skeleton`: a built-in template name or a .toml path; errors start with `option` (the command
// line option that named the template, "--skeleton") or the static trial's path.
StatusOr<std::unique_ptr<SkeletonSubject>> MakeSkeletonSubject(const std::string& skeleton,
                                                               const std::string& solver,
                                                               const MarkerTake& static_trial,
                                                               const std::string& static_path,
                                                               const std::string& option);

// One skeleton's orientation per segment and frame, with its static-trial orientation: enough
// to compare joint rotations between skeletons whose segment frames are built differently.
struct SegmentRotations {
  std::vector<std::string> segments;
  std::vector<int> parents;  // -1: root (compared as world orientation).
  int64_t num_frames = 0;
  // Frame-major world_from_segment rotations, and whether each is known.
  std::vector<Eigen::Quaterniond> world_from_segment;
  std::vector<uint8_t> valid;
  // world_from_segment in the static trial (the reference that maps one skeleton's frames onto
  // the other's).
  std::vector<Eigen::Quaterniond> static_world_from_segment;

  int num_segments() const { return static_cast<int>(segments.size()); }
  size_t Index(int64_t frame, int segment) const {
    return static_cast<size_t>(frame) * segments.size() + static_cast<size_t>(segment);
  }
};

// A solved motion's rotations (static: the subject calibration's segment poses).
SegmentRotations RotationsOfMotion(const SkeletonModel& model, const SkeletonMotion& motion);

// The simulator's true rotations (ExportSegmentPoses of the take), with the static reference
// averaged over the frames of its static trial.
SegmentRotations RotationsOfTruth(const sim::SegmentPoseTake& take,
                                  const sim::SegmentPoseTake& static_trial);

// Per segment present in both (by name), how far the joint rotation of `estimate` is from that of
// `reference`. The frames of the two differ by a constant rotation per segment (each builds its
// axes from its own markers); the static trial measures it: estimate frames are mapped into the
// reference's as R_est(t) * R_est_static^T * R_ref_static, then the joint rotation is
// parent^T * segment of the mapped frames (for a root or a segment whose parent is absent from
// the other, the world orientation) and the error the angle between the two rotations (deg).
// Also per-axis differences of the Euler angles in `order` (mean absolute, deg).
struct RotationError {
  std::string segment;
  int64_t frames = 0;  // Frames where both are known.
  double mean_deg = 0, max_deg = 0;
  Eigen::Vector3d mean_abs_euler_deg = Eigen::Vector3d::Zero();  // First, second, third axis.
};
std::vector<RotationError> CompareRotations(const SegmentRotations& estimate,
                                            const SegmentRotations& reference, EulerOrder order);

// Per segment present in both by name: |estimate joint - reference point| over frames where both
// are valid. `reference` is a take whose labels are segment names (the simulator's joint
// centres) or "<segment>_jc" (JointCentreTake).
struct PointError {
  std::string segment;
  int64_t frames = 0;
  double mean_mm = 0, rms_mm = 0, max_mm = 0;
};
std::vector<PointError> CompareJointCentres(const SkeletonModel& model,
                                            const SkeletonMotion& motion,
                                            const MarkerTake& reference);

// The simulator's hip shift per frame: how far each true hip centre (the l_thigh / r_thigh
// segment origin of the truth poses) is from its place in the true pelvis frame averaged over the
// static trial, mm; [0] left, [1] right.
std::vector<std::array<double, 2>> TrueHipShift(const sim::SegmentPoseTake& poses,
                                                const sim::SegmentPoseTake& static_poses);

// The solved hips (l_thigh, r_thigh joints, both sides pooled) against the true ones (`truth`:
// labels are segment names) over the frames where `shift` exceeds `min_shift_mm`: where a
// fixed-offset hip must be wrong.
PointError HipErrorWhereShifted(const SkeletonModel& model, const SkeletonMotion& motion,
                                const MarkerTake& truth,
                                const std::vector<std::array<double, 2>>& shift,
                                double min_shift_mm);

// Marker residual summary of a motion: per frame (ComputeMarkerResiduals) and over the take.
struct ResidualSummary {
  std::vector<MarkerResiduals> frames;
  double rms_mm = 0;  // Over every marker sample with a residual.
  double max_mm = 0;
  std::string worst_marker;
  int64_t worst_row = -1;  // Row of max_mm; -1 when no marker had a residual.
  int64_t samples = 0;
};
ResidualSummary SummariseResiduals(const SkeletonModel& model, const SkeletonMotion& motion,
                                   const MarkerTake& take);

// The hip (every IK chain's end): solved end joint against the capsule target, and where it sits
// in the pelvis (the chain's target frame) relative to its static place.
struct ChainBehaviour {
  std::string chain;
  int64_t frames = 0;
  double residual_mean_mm = 0, residual_max_mm = 0;  // |end - target| (the seed's pull).
  int64_t straight_frames = 0;
  double shift_mean_mm = 0, shift_max_mm = 0;  // |end in parent frame - static|.
};
std::vector<ChainBehaviour> DescribeChains(const SkeletonModel& model,
                                           const SkeletonMotion& motion);

// `mocap solve --compare`: one take solved with two skeletons, as text (and JSON by the command).
struct SkeletonComparison {
  std::string first, second;  // Template names.
  int64_t first_frame = 1;    // The take's first frame number (rows are printed as frames).
  std::vector<RotationError> rotations;  // second against first.
  std::vector<PointError> joints;        // second's joint centres against first's.
  ResidualSummary first_residuals, second_residuals;
  std::vector<ChainBehaviour> first_chains, second_chains;
};
SkeletonComparison CompareSkeletons(const SkeletonModel& first_model,
                                    const SkeletonMotion& first_motion,
                                    const SkeletonModel& second_model,
                                    const SkeletonMotion& second_motion, const MarkerTake& take,
                                    EulerOrder order);
std::string FormatComparison(const SkeletonComparison& comparison);

}  // namespace mocap::apps
