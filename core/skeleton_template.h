// SPDX-License-Identifier: Apache-2.0
// Skeleton templates as data (joint centres and segment frames as expressions over markers, FK /
// IK drive, IK chains), their per-frame evaluation, and the subject calibration from the static
// trial (bone lengths, hip capsule offsets, markers in their segment frames), after
// seed-method.md "Skeleton model" and "The hip".
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/marker_set.h"
#include "core/marker_take.h"
#include "core/rigid3d.h"
#include "core/status.h"

namespace mocap {

// What moves a segment in the solve (seed-method.md, "Skeleton model"): FK for the spine, neck,
// head, hands and feet (the frame comes straight from its markers), IK for the legs and arms.
enum class SegmentDrive { kFk, kIk };

// Where an IK chain's end effector (the hip, the shoulder) is pulled to.
enum class IkTarget {
  // The joint capsule: the end joint's static-trial position, fixed in the end segment's parent
  // frame. Bone lengths stay fixed, so the solved joint may stop short of it: the seed's hip
  // that moves off its usual place (seed-method.md, "The hip").
  kCapsule,
  // Pinned at the end joint's expression every frame (the conventional fixed-offset hip).
  kFixed,
};

// How a segment's local frame is built each frame. Axes are 0 = x, 1 = y, 2 = z. The primary
// axis points from primary_points[0] to primary_points[1]; the secondary direction (from
// secondary_points[0] to [1]) is made orthogonal to it (Gram-Schmidt); the third axis completes
// a right-handed frame. Points are expressions (see SkeletonSegment::joint).
struct SkeletonFrameSpec {
  bool from_parent = false;  // frame = "parent": the parent's orientation (segments without
                             // markers of their own, such as the toes).
  std::string origin;        // Expression; empty: the segment's joint centre.
  int primary_axis = 2;
  std::array<std::string, 2> primary_points;
  int secondary_axis = 0;
  std::array<std::string, 2> secondary_points;
};

struct SkeletonSegment {
  std::string name;
  std::string parent;  // Empty for the root.
  int parent_index = -1;
  // The joint centre (the segment's proximal joint) as an expression over markers:
  //   NAME                       a marker
  //   mid(A, B)                  midpoint
  //   mean(A, B, ...)            centroid
  //   wmean(A:0.3, B:0.7, ...)   weighted mean (weights need not sum to 1, their sum > 0)
  //   offset(P, AXIS, MM)        P moved MM along an axis: x|y|z of this segment, or SEG.x|y|z
  //   offset(P, SEG, DX, DY, DZ) P + R_world_from_SEG * (DX, DY, DZ), mm
  //   joint(SEG), origin(SEG)    another segment's joint centre or frame origin
  // Arguments nest: the seed's knee is mid(mid(LKNE, LKNM), LKNF).
  std::string joint;
  SkeletonFrameSpec frame;
  SegmentDrive drive = SegmentDrive::kFk;
  std::vector<std::string> markers;  // Markers riding on this segment (for the calibration).
};

struct IkChain {
  std::string name;
  std::string root;  // Segment whose joint is the chain's root (the ankle: the foot's joint).
  std::string end;   // Segment whose joint is the end effector (the hip: the thigh's joint).
  int root_index = -1;
  int end_index = -1;
  // From the end segment down to the root's parent (the thigh, the shank), each driven by IK.
  std::vector<int> segments;
  IkTarget target = IkTarget::kCapsule;
  std::string pole;  // Optional expression: a point the middle joint bends towards.
};

class SkeletonEvaluator;

class SkeletonTemplate {
 public:
  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  const std::string& marker_set() const { return marker_set_; }
  const std::vector<SkeletonSegment>& segments() const { return segments_; }
  const std::vector<IkChain>& ik_chains() const { return ik_chains_; }
  int num_segments() const { return static_cast<int>(segments_.size()); }
  // Every marker the template names (in expressions or segment marker lists), first use first;
  // the index space of SkeletonEvaluator::EvaluatePoints.
  const std::vector<std::string>& marker_names() const { return marker_names_; }
  int SegmentIndex(std::string_view name) const;  // -1 when absent.
  int MarkerIndex(std::string_view name) const;   // -1 when absent.

  // Compiled expression tree, private to the evaluator.
  struct Node {
    enum Kind { kMarker, kJoint, kOrigin, kMid, kMean, kWmean, kOffsetAxis, kOffsetVector };
    Kind kind = kMarker;
    int index = -1;  // Marker (kMarker) or segment (kJoint, kOrigin, kOffset*).
    int axis = 0;    // kOffsetAxis.
    double mm = 0;   // kOffsetAxis.
    Eigen::Vector3d vector_mm = Eigen::Vector3d::Zero();  // kOffsetVector.
    std::vector<int> args;                                // Child node indices.
    std::vector<double> weights;                          // kWmean, normalised to sum 1.
  };

 private:
  friend StatusOr<SkeletonTemplate> ParseSkeletonTemplate(std::string_view, const std::string&,
                                                          const MarkerSet*);
  friend class SkeletonEvaluator;
  std::string name_;
  std::string description_;
  std::string marker_set_;
  std::vector<SkeletonSegment> segments_;
  std::vector<IkChain> ik_chains_;
  std::vector<std::string> marker_names_;
  std::vector<Node> nodes_;
  struct SegmentExprs {
    int joint = -1, origin = -1;                        // origin -1: the joint.
    std::array<int, 4> axis_points = {-1, -1, -1, -1};  // primary a, b; secondary a, b.
  };
  std::vector<SegmentExprs> exprs_;
  std::vector<int> pole_exprs_;  // Per IK chain, -1 when none.
};

// Parses a skeleton template from TOML text; `source` names it in messages (a file name).
// Format: top-level `name`, optional `description`, `marker_set` (the marker set whose names
// the template uses); one [[segment]] per segment (parents first) with `name`, `parent` (""
// for the one root), `joint` (expression), `drive` ("fk" | "ik"), `markers` (array of names)
// and `frame`: either "parent" or a table { origin = EXPR (optional), primary = "x|y|z",
// x|y|z = [FROM, TO] for the primary and exactly one other axis [FROM, TO] as the secondary };
// one [[ik_chain]] per chain with `name`, `root`, `end`, `target` ("capsule" | "fixed") and an
// optional `pole`. When `marker_set` is not null every marker named must be in it. Errors name
// the source, the segment (index and name), the field and the unknown marker or segment, e.g.
// "t.toml: segment 19 (l_shank): 'joint': unknown marker 'LKNX' (not in marker set ballet72)".
// Cyclic definitions (a joint built on its own frame, ...) are rejected here.
StatusOr<SkeletonTemplate> ParseSkeletonTemplate(std::string_view toml_text,
                                                 const std::string& source,
                                                 const MarkerSet* marker_set);

// Reads and parses a template file, checking its names against its `marker_set` (a built-in
// name, or a .toml path relative to the template's folder).
StatusOr<SkeletonTemplate> LoadSkeletonTemplate(const std::string& path);

// data/skeletons/<name>.toml ("ballet72", "superandre30"), or a path ending in .toml.
StatusOr<SkeletonTemplate> LoadBuiltinSkeletonTemplate(std::string_view name_or_path);

// Evaluates a template on one frame of markers: every joint centre, frame origin and
// world_from_segment. Buffers are sized once, so evaluating frame after frame allocates nothing.
// Missing markers make the values that depend on them unknown, and the Status says which marker.
class SkeletonEvaluator {
 public:
  explicit SkeletonEvaluator(const SkeletonTemplate& skeleton);

  // Maps the template's markers to the points of a take with these labels; markers absent
  // from the labels are always missing. Returns the number of template markers found.
  int BindLabels(const std::vector<std::string>& labels);

  // Evaluates frame `frame` (0-based row) of `take` through the labels bound last.
  void Evaluate(const MarkerTake& take, int64_t frame);
  // Evaluates positions given in marker_names() order (valid[i] == 0: missing).
  void EvaluatePoints(const std::vector<Eigen::Vector3d>& marker_positions_mm,
                      const std::vector<uint8_t>& valid);

  // Results of the last evaluation; unknown values give an error naming the segment and the
  // missing marker (or the degenerate frame).
  StatusOr<Eigen::Vector3d> Joint(int segment) const;
  StatusOr<Eigen::Vector3d> Origin(int segment) const;
  StatusOr<Rigid3d> WorldFromSegment(int segment) const;
  // The rotation matrix world_from_segment (columns: the segment's x, y, z in the world).
  StatusOr<Eigen::Matrix3d> Rotation(int segment) const;
  // The pole point of IK chain `chain` on the markers of the last evaluation.
  StatusOr<Eigen::Vector3d> PoleOf(int chain);

  const SkeletonTemplate& skeleton() const { return skeleton_; }

 private:
  enum State : uint8_t { kTodo, kBusy, kOk, kFailed };
  // Why a value is unknown: a missing marker, a degenerate frame, a cycle, plus the segment.
  struct Failure {
    int kind = 0;  // 0 none, 1 missing marker, 2 degenerate frame, 3 cycle, 4 root "parent".
    int index = -1;
  };
  bool EvalNode(int node, int segment, Eigen::Vector3d* out, Failure* why);
  bool ResolveJoint(int segment, Failure* why);
  bool ResolveRotation(int segment, Failure* why);
  bool ResolveOrigin(int segment, Failure* why);
  void EvaluateAll();
  Status FailureStatus(int segment, const char* what, const Failure& why) const;

  const SkeletonTemplate& skeleton_;
  std::vector<int> take_point_of_marker_;
  std::vector<Eigen::Vector3d> marker_mm_;
  std::vector<uint8_t> marker_valid_;
  std::vector<Eigen::Vector3d> joint_mm_, origin_mm_;
  std::vector<Eigen::Matrix3d> rotation_;
  std::vector<uint8_t> joint_state_, origin_state_, rotation_state_;
  std::vector<Failure> joint_why_, origin_why_, rotation_why_;
};

// A subject's skeleton measured in the static trial (seed-method.md, "Restoring lost markers"
// step 3 and "The hip").
struct SubjectCalibration {
  std::string skeleton;         // Template name.
  int64_t frames_averaged = 0;  // Static-trial frames with markers.
  struct Segment {
    std::string name;
    std::string parent;                                            // Empty for the root.
    Eigen::Vector3d joint_in_parent_mm = Eigen::Vector3d::Zero();  // Parent frame (BVH offset).
    double bone_length_mm = 0;   // Parent joint to this joint; 0 for the root.
    Rigid3d world_from_segment;  // In the static trial.
    // The segment's own joint centre in its own frame (zero when the frame's origin is the
    // joint); with joint_in_parent_mm this makes the rigid hierarchy of core/skeleton_model.h.
    Eigen::Vector3d joint_in_segment_mm = Eigen::Vector3d::Zero();
  };
  std::vector<Segment> segments;
  // Each IK chain's end joint in the end segment's parent frame: the hip joint capsule in the
  // pelvis frame for a leg.
  struct Capsule {
    std::string chain;
    std::string segment;        // The end segment (l_thigh).
    std::string frame_segment;  // Its parent, the frame of the offset (pelvis).
    Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  };
  std::vector<Capsule> capsules;
  struct Marker {
    std::string name;
    std::string segment;
    Eigen::Vector3d position_in_segment_mm = Eigen::Vector3d::Zero();
  };
  std::vector<Marker> markers;
  std::vector<std::string> missing_markers;  // Assigned to a segment but absent in the trial.

  int SegmentIndex(std::string_view name) const;  // -1 when absent.
};

// Averages every marker over the valid frames of the static trial, evaluates the template on
// the mean and measures the calibration. Errors: the template's joints or frames cannot be
// built (the message names the segment and the missing marker), no frame has any marker.
StatusOr<SubjectCalibration> CalibrateSubject(const SkeletonTemplate& skeleton,
                                              const MarkerTake& static_trial);

// subject.toml: top-level `skeleton`, `frames_averaged`, then [[segment]] (name, parent,
// joint_in_parent_mm, bone_length_mm, static_rotation_wxyz, static_translation_mm,
// joint_in_segment_mm: optional on reading, derived from the parent's static pose if absent,
// zero for a root without it),
// [[capsule]] (chain, segment, frame_segment, position_mm) and [[marker]] (name, segment,
// position_mm). Written atomically; errors name the path and the field.
Status SaveSubjectCalibration(const std::string& path, const SubjectCalibration& calibration);
StatusOr<SubjectCalibration> LoadSubjectCalibration(const std::string& path);

}  // namespace mocap
