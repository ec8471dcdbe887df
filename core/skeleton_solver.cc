// SPDX-License-Identifier: Apache-2.0
// The seed's skeleton solver: FK from the template's marker arithmetic, analytic two-bone IK for
// the legs and arms aimed at the joint capsules (seed-method.md, "Skeleton model", "The hip").
#include "core/skeleton_solver.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace mocap {
namespace {

// Below this a direction is taken as undefined (mm; markers are tens of mm apart).
constexpr double kTinyMm = 1e-9;

}  // namespace

SeedSkeletonSolver::SeedSkeletonSolver(const SkeletonTemplate& skeleton,
                                       const SubjectCalibration& calibration)
    : skeleton_(skeleton), calibration_(calibration), evaluator_(skeleton_) {}

StatusOr<std::unique_ptr<SeedSkeletonSolver>> SeedSkeletonSolver::Create(
    const SkeletonTemplate& skeleton, const SubjectCalibration& calibration) {
  if (calibration.skeleton != skeleton.name()) {
    return Status::Error("seed solver: the calibration is of skeleton '" + calibration.skeleton +
                         "', the template is '" + skeleton.name() + "'");
  }
  // The calibration's segments in template order.
  std::vector<const SubjectCalibration::Segment*> cal(static_cast<size_t>(skeleton.num_segments()));
  for (int s = 0; s < skeleton.num_segments(); ++s) {
    const SkeletonSegment& spec = skeleton.segments()[static_cast<size_t>(s)];
    const int c = calibration.SegmentIndex(spec.name);
    if (c < 0) {
      return Status::Error("seed solver: segment '" + spec.name +
                           "' of the template is not in the calibration");
    }
    cal[static_cast<size_t>(s)] = &calibration.segments[static_cast<size_t>(c)];
  }
  std::unique_ptr<SeedSkeletonSolver> solver(new SeedSkeletonSolver(skeleton, calibration));
  solver->segment_setup_.resize(static_cast<size_t>(skeleton.num_segments()));
  for (size_t i = 0; i < skeleton.ik_chains().size(); ++i) {
    const IkChain& chain = skeleton.ik_chains()[i];
    const std::string where = "seed solver: chain '" + chain.name + "': ";
    if (chain.segments.size() != 2) {
      return Status::Error(where +
                           "the two-bone IK needs exactly two IK segments between 'end' "
                           "and 'root', got " +
                           std::to_string(chain.segments.size()));
    }
    ChainSetup setup;
    setup.end = chain.segments[0];
    setup.middle = chain.segments[1];
    setup.root = chain.root_index;
    setup.target_frame = skeleton.segments()[static_cast<size_t>(setup.end)].parent_index;
    if (chain.target == IkTarget::kCapsule) {
      const auto capsule =
          std::find_if(calibration.capsules.begin(), calibration.capsules.end(),
                       [&](const SubjectCalibration::Capsule& c) { return c.chain == chain.name; });
      if (capsule == calibration.capsules.end()) {
        return Status::Error(where + "no [[capsule]] for the chain in the calibration");
      }
      setup.capsule_in_parent_mm = capsule->position_mm;
    }
    // Bone lengths: a segment's bone runs from its parent's joint to its own joint.
    setup.upper_mm = cal[static_cast<size_t>(setup.middle)]->bone_length_mm;
    setup.lower_mm = cal[static_cast<size_t>(setup.root)]->bone_length_mm;
    if (!(setup.upper_mm > 0) || !(setup.lower_mm > 0)) {
      return Status::Error(where + "zero bone length in the calibration (segments '" +
                           skeleton.segments()[static_cast<size_t>(setup.middle)].name + "', '" +
                           chain.root + "')");
    }
    // Static trial: each IK segment's frame origin relative to its joint, and the bone vectors in
    // the segment frames (the next joint as seen from this joint).
    for (int s : {setup.end, setup.middle}) {
      const SubjectCalibration::Segment& seg = *cal[static_cast<size_t>(s)];
      const int parent = skeleton.segments()[static_cast<size_t>(s)].parent_index;
      const Eigen::Vector3d joint_world =
          cal[static_cast<size_t>(parent)]->world_from_segment * seg.joint_in_parent_mm;
      SegmentSetup& ss = solver->segment_setup_[static_cast<size_t>(s)];
      ss.chain = static_cast<int>(i);
      ss.origin_from_joint_in_segment = seg.world_from_segment.rotation.conjugate() *
                                        (seg.world_from_segment.translation - joint_world);
    }
    setup.upper_in_end =
        cal[static_cast<size_t>(setup.middle)]->joint_in_parent_mm +
        solver->segment_setup_[static_cast<size_t>(setup.end)].origin_from_joint_in_segment;
    setup.lower_in_middle =
        cal[static_cast<size_t>(setup.root)]->joint_in_parent_mm +
        solver->segment_setup_[static_cast<size_t>(setup.middle)].origin_from_joint_in_segment;
    if (setup.upper_in_end.norm() < kTinyMm || setup.lower_in_middle.norm() < kTinyMm) {
      return Status::Error(where + "degenerate bone vector in the calibration");
    }
    solver->chains_.push_back(setup);
  }
  return solver;
}

SkeletonPose SeedSkeletonSolver::MakePose() const {
  SkeletonPose pose;
  pose.segments.resize(static_cast<size_t>(skeleton_.num_segments()));
  pose.chains.resize(chains_.size());
  return pose;
}

Status SeedSkeletonSolver::Solve(const MarkerTake& take, int64_t frame, SkeletonPose* pose) {
  if (pose == nullptr) return Status::Error("seed solver: pose is null");
  if (frame < 0 || frame >= take.num_frames) {
    return Status::Error("seed solver: row " + std::to_string(frame) + " out of range [0, " +
                         std::to_string(take.num_frames) + ")");
  }
  if (&take != bound_take_ || take.labels.size() != bound_labels_) {
    evaluator_.BindLabels(take.labels);
    bound_take_ = &take;
    bound_labels_ = take.labels.size();
    // A new take: the previous frame's bend directions belong to another motion.
    for (ChainSetup& chain : chains_) chain.last_bend.setZero();
  }
  if (pose->segments.size() != static_cast<size_t>(skeleton_.num_segments()) ||
      pose->chains.size() != chains_.size()) {
    *pose = MakePose();
  }
  pose->frame = frame;
  evaluator_.Evaluate(take, frame);
  // FK first: the chains need their root joints and the frames that carry their capsules.
  for (int s = 0; s < skeleton_.num_segments(); ++s) {
    if (segment_setup_[static_cast<size_t>(s)].chain < 0) SolveFk(s, pose);
  }
  for (int c = 0; c < static_cast<int>(chains_.size()); ++c) SolveChain(c, pose);

  pose->num_valid_segments = 0;
  for (int s = 0; s < skeleton_.num_segments(); ++s) {
    SkeletonPose::Segment& seg = pose->segments[static_cast<size_t>(s)];
    pose->num_valid_segments += seg.valid ? 1 : 0;
    const int parent = skeleton_.segments()[static_cast<size_t>(s)].parent_index;
    if (parent < 0) {
      seg.local_valid = seg.valid;
      seg.parent_from_segment = seg.world_from_segment.rotation;
      continue;
    }
    const SkeletonPose::Segment& up = pose->segments[static_cast<size_t>(parent)];
    seg.local_valid = seg.valid && up.valid;
    if (seg.local_valid) {
      seg.parent_from_segment =
          (up.world_from_segment.rotation.conjugate() * seg.world_from_segment.rotation)
              .normalized();
    }
  }
  return Status::Ok();
}

void SeedSkeletonSolver::SolveFk(int segment, SkeletonPose* pose) {
  SkeletonPose::Segment& seg = pose->segments[static_cast<size_t>(segment)];
  StatusOr<Eigen::Vector3d> joint = evaluator_.Joint(segment);
  if (!joint.ok()) {
    seg.valid = false;
    seg.message = joint.message();
    return;
  }
  StatusOr<Rigid3d> world_from = evaluator_.WorldFromSegment(segment);
  if (!world_from.ok()) {
    seg.valid = false;
    seg.message = world_from.message();
    return;
  }
  seg.joint_mm = *joint;
  seg.world_from_segment = *world_from;
  seg.valid = true;
  seg.message.clear();
}

void SeedSkeletonSolver::PlaceIkSegment(int segment, const Eigen::Vector3d& joint_mm,
                                        const Eigen::Vector3d& bone_in_segment,
                                        const Eigen::Vector3d& bone_direction, SkeletonPose* pose) {
  SkeletonPose::Segment& seg = pose->segments[static_cast<size_t>(segment)];
  StatusOr<Eigen::Matrix3d> measured = evaluator_.Rotation(segment);
  if (!measured.ok()) {
    seg.valid = false;
    seg.message = measured.message();
    return;
  }
  // The marker frame keeps the twist about the bone; the smallest rotation that lays the
  // calibrated bone along the solved one corrects the rest (the IK decides where the bone points).
  const Eigen::Vector3d measured_bone = (*measured * bone_in_segment).normalized();
  const Eigen::Quaterniond align =
      Eigen::Quaterniond::FromTwoVectors(measured_bone, bone_direction);
  const Eigen::Quaterniond rotation = (align * Eigen::Quaterniond(*measured)).normalized();
  seg.joint_mm = joint_mm;
  seg.world_from_segment = Rigid3d(
      rotation,
      joint_mm +
          rotation * segment_setup_[static_cast<size_t>(segment)].origin_from_joint_in_segment);
  seg.valid = true;
  seg.message.clear();
}

void SeedSkeletonSolver::SolveChain(int chain_index, SkeletonPose* pose) {
  ChainSetup& setup = chains_[static_cast<size_t>(chain_index)];
  const IkChain& spec = skeleton_.ik_chains()[static_cast<size_t>(chain_index)];
  SkeletonPose::Chain& out = pose->chains[static_cast<size_t>(chain_index)];
  auto fail = [&](const std::string& why) {
    out.valid = false;
    out.residual_mm = 0;
    out.straight = false;
    out.message = why;
    for (int s : {setup.end, setup.middle}) {
      SkeletonPose::Segment& seg = pose->segments[static_cast<size_t>(s)];
      seg.valid = false;
      seg.message = "segment '" + skeleton_.segments()[static_cast<size_t>(s)].name +
                    "': IK chain '" + spec.name + "': " + why;
    }
  };

  // The root: the ankle (wrist) joint centre from its markers.
  const SkeletonPose::Segment& root_seg = pose->segments[static_cast<size_t>(setup.root)];
  Eigen::Vector3d root_mm;
  if (root_seg.valid) {
    root_mm = root_seg.joint_mm;
  } else {
    StatusOr<Eigen::Vector3d> joint = evaluator_.Joint(setup.root);
    if (!joint.ok()) return fail(joint.message());
    root_mm = *joint;
  }
  // The target: the capsule, fixed in the end segment's parent and following it every frame.
  Eigen::Vector3d target_mm;
  if (spec.target == IkTarget::kCapsule) {
    const SkeletonPose::Segment& frame_seg =
        pose->segments[static_cast<size_t>(setup.target_frame)];
    if (!frame_seg.valid) return fail(frame_seg.message);
    target_mm = frame_seg.world_from_segment * setup.capsule_in_parent_mm;
  } else {
    StatusOr<Eigen::Vector3d> joint = evaluator_.Joint(setup.end);
    if (!joint.ok()) return fail(joint.message());
    target_mm = *joint;
  }
  const Eigen::Vector3d to_target = target_mm - root_mm;
  const double distance = to_target.norm();
  if (distance < kTinyMm) return fail("the target coincides with the root joint");
  const Eigen::Vector3d u = to_target / distance;

  // The bend direction: towards the pole, perpendicular to the root-target line.
  auto perpendicular = [&](const Eigen::Vector3d& point) {
    const Eigen::Vector3d p = point - root_mm;
    return Eigen::Vector3d(p - p.dot(u) * u);
  };
  Eigen::Vector3d bend = Eigen::Vector3d::Zero();
  if (!spec.pole.empty()) {
    StatusOr<Eigen::Vector3d> p = evaluator_.PoleOf(chain_index);
    if (p.ok()) bend = perpendicular(*p);
  }
  if (bend.norm() < kTinyMm) {
    StatusOr<Eigen::Vector3d> middle = evaluator_.Joint(setup.middle);
    if (middle.ok()) bend = perpendicular(*middle);
  }
  // The chain's parent frame (the pelvis for a leg), when solved: the previous bend direction is
  // kept in it, so that a knee whose pole marker is lost turns with the body (a pirouette) rather
  // than pointing the way it did in the world when the marker was last seen.
  const SkeletonPose::Segment* body =
      setup.target_frame >= 0 ? &pose->segments[static_cast<size_t>(setup.target_frame)] : nullptr;
  const bool body_valid = body != nullptr && body->valid;
  if (bend.norm() < kTinyMm && setup.last_bend.squaredNorm() > 0) {
    // Saved in the body frame but the body is lost now: the saved vector is the best guess left.
    const Eigen::Vector3d last =
        setup.last_bend_in_body && body_valid
            ? Eigen::Vector3d(body->world_from_segment.rotation * setup.last_bend)
            : setup.last_bend;
    bend = last - last.dot(u) * u;
  }
  const double bend_norm = bend.norm();
  const double upper = setup.upper_mm, lower = setup.lower_mm;
  Eigen::Vector3d end_mm, middle_mm;
  out.straight = false;
  if (distance >= upper + lower) {
    // Out of reach: the chain lies straight along the line and stops short of the target.
    middle_mm = root_mm + lower * u;
    end_mm = root_mm + (upper + lower) * u;
    out.straight = true;
  } else if (distance <= std::abs(upper - lower)) {
    // Closer than the bones can fold: folded flat, the end effector beyond the target.
    middle_mm = root_mm + (lower >= upper ? lower : -lower) * u;
    end_mm = root_mm + std::abs(upper - lower) * u;
  } else {
    if (bend_norm < kTinyMm) {
      return fail("no bend direction: pole '" + spec.pole +
                  "' and the middle joint are missing or on the line, and no earlier frame");
    }
    // Law of cosines in the bend plane: the middle joint's distance along the line and from it.
    const double along = (distance * distance + lower * lower - upper * upper) / (2 * distance);
    const double across = std::sqrt(std::max(0.0, lower * lower - along * along));
    middle_mm = root_mm + along * u + (across / bend_norm) * bend;
    end_mm = target_mm;
  }
  if (bend_norm >= kTinyMm) {
    setup.last_bend = bend / bend_norm;
    setup.last_bend_in_body = body_valid;
    if (body_valid)
      setup.last_bend = body->world_from_segment.rotation.conjugate() * setup.last_bend;
  }

  out.valid = true;
  out.message.clear();
  out.residual_mm = (end_mm - target_mm).norm();
  if (spec.target == IkTarget::kFixed) {
    // The conventional model pins the hip: the chain solved from the root is moved whole so that
    // its end sits on the target; the shortfall now shows at the root instead.
    middle_mm += target_mm - end_mm;
    end_mm = target_mm;
  }
  out.end_mm = end_mm;
  out.middle_mm = middle_mm;
  out.target_mm = target_mm;
  // (With a pinned end and the root out of reach the shank no longer ends at the root: its
  // direction is still the one to the root.)
  PlaceIkSegment(setup.end, end_mm, setup.upper_in_end, (middle_mm - end_mm) / upper, pose);
  PlaceIkSegment(setup.middle, middle_mm, setup.lower_in_middle, (root_mm - middle_mm).normalized(),
                 pose);
}

}  // namespace mocap
