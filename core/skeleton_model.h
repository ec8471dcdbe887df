// SPDX-License-Identifier: Apache-2.0
// A subject's skeleton as a rigid hierarchy (fixed offsets from the static trial): forward
// kinematics from joint rotations, markers predicted by a solved pose, and the marker residual
// (measured marker against the marker the solved skeleton puts there) that both solvers report.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/marker_take.h"
#include "core/rigid3d.h"
#include "core/skeleton_solver.h"
#include "core/skeleton_template.h"
#include "core/status.h"

namespace mocap {

// The rigid hierarchy: each segment rotates about its joint centre, which is fixed in its
// parent's frame:
//   world_from_segment(s) = world_from_segment(parent) * T(joint_in_parent(s)) * R(s)
//                           * T(-joint_in_segment(s)),
// where R(s) = parent_from_segment (the joint rotation, what Euler angles decompose); for the
// root world_from_segment = T(root joint, world) * R(root) * T(-joint_in_segment(root)).
// Every length is the static trial's, so this is the conventional model an optimiser fits
// (and a BVH file stores); the seed's solver moves joints off it (the hip) and reports how far.
class SkeletonModel {
 public:
  // Errors: the calibration does not match the template (segment names, order or parents
  // differ; the message names the segment), a marker of the calibration names an unknown segment.
  static StatusOr<SkeletonModel> Create(const SkeletonTemplate& skeleton,
                                        const SubjectCalibration& calibration);

  struct Segment {
    std::string name;
    int parent = -1;
    Eigen::Vector3d joint_in_parent_mm = Eigen::Vector3d::Zero();   // Parent's frame.
    Eigen::Vector3d joint_in_segment_mm = Eigen::Vector3d::Zero();  // Own frame.
    // The joint relative to the parent's joint, in the parent's axes: the BVH OFFSET.
    Eigen::Vector3d offset_from_parent_joint_mm = Eigen::Vector3d::Zero();
    // parent_from_segment in the static trial (the root: world_from_root).
    Eigen::Quaterniond static_parent_from_segment = Eigen::Quaterniond::Identity();
    // frame = "parent" in the template: the segment turns with its parent, R(s) is the
    // static one and not a degree of freedom.
    bool rotation_fixed = false;
    // Driven by IK in the template (thigh, shank, upper arm, forearm).
    bool ik = false;
    std::vector<int> children;
    // The farthest point of the segment used for a BVH End Site when it has no children: the
    // mean of its markers in its own frame relative to its joint (zero when it has none).
    Eigen::Vector3d end_site_mm = Eigen::Vector3d::Zero();
  };
  struct Marker {
    std::string name;
    int segment = -1;
    Eigen::Vector3d position_in_segment_mm = Eigen::Vector3d::Zero();
  };

  int num_segments() const { return static_cast<int>(segments_.size()); }
  const std::vector<Segment>& segments() const { return segments_; }
  const Segment& segment(int s) const { return segments_[static_cast<size_t>(s)]; }
  const std::vector<Marker>& markers() const { return markers_; }
  const SkeletonTemplate& skeleton() const { return skeleton_; }
  const SubjectCalibration& calibration() const { return calibration_; }

  // For each marker of markers(), the index of the point with that label in `labels`, or -1.
  std::vector<int> BindLabels(const std::vector<std::string>& labels) const;

  // Forward kinematics: `parent_from_segment` (template order, unit quaternions; the root's is
  // world_from_root) and the root joint in the world give every segment's world_from_segment
  // and joint centre. Output vectors are resized (no allocation once they have the size).
  void Forward(const Eigen::Vector3d& root_joint_mm,
               const std::vector<Eigen::Quaterniond>& parent_from_segment,
               std::vector<Rigid3d>* world_from_segment,
               std::vector<Eigen::Vector3d>* joint_mm) const;

  // Fills `pose` (sized to this skeleton) from FK: every segment valid, local rotations set,
  // chains' end/middle joints from the FK joints, target = the capsule, residual 0.
  void PoseFromRotations(const Eigen::Vector3d& root_joint_mm,
                         const std::vector<Eigen::Quaterniond>& parent_from_segment,
                         SkeletonPose* pose) const;

  // Where marker `marker` (index into markers()) is according to `pose`: the segment's
  // world_from_segment times the marker's calibrated position; nullopt when that segment is not
  // valid in the pose.
  std::optional<Eigen::Vector3d> PredictMarker(int marker, const SkeletonPose& pose) const;

 private:
  SkeletonModel(const SkeletonTemplate& skeleton, const SubjectCalibration& calibration)
      : skeleton_(skeleton), calibration_(calibration) {}
  // One FK step: segment `segment`'s world pose and joint from its parent's world pose (null
  // for the root, which then sits at root_joint_mm) and its joint rotation.
  Rigid3d Place(int segment, const Rigid3d* world_from_parent, const Eigen::Vector3d& root_joint_mm,
                const Eigen::Quaterniond& parent_from_segment, Eigen::Vector3d* joint_mm) const;
  SkeletonTemplate skeleton_;
  SubjectCalibration calibration_;
  std::vector<Segment> segments_;
  std::vector<Marker> markers_;
};

// One frame's marker residuals: |measured - predicted| for every model marker that is measured
// in the frame and whose segment the pose has solved.
struct MarkerResiduals {
  std::vector<double> residual_mm;  // Per model marker; NaN where not available.
  int count = 0;                    // Markers with a residual.
  double rms_mm = 0;
  double max_mm = 0;
  int worst = -1;  // Model marker of max_mm, -1 when count == 0.
};

// `point_of_marker` is SkeletonModel::BindLabels(take.labels). `out` is resized once and reused.
void ComputeMarkerResiduals(const SkeletonModel& model, const std::vector<int>& point_of_marker,
                            const MarkerTake& take, int64_t frame, const SkeletonPose& pose,
                            MarkerResiduals* out);

}  // namespace mocap
