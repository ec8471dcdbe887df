// SPDX-License-Identifier: Apache-2.0
// The rigid skeleton of a subject: construction from the calibration, FK, predicted markers.
#include "core/skeleton_model.h"

#include <cmath>
#include <limits>
#include <utility>

namespace mocap {

StatusOr<SkeletonModel> SkeletonModel::Create(const SkeletonTemplate& skeleton,
                                              const SubjectCalibration& calibration) {
  const std::string where = "skeleton model '" + skeleton.name() + "': ";
  if (calibration.segments.size() != static_cast<size_t>(skeleton.num_segments())) {
    // Name the first segment one side has and the other lacks, so the user knows which.
    std::string which;
    for (const SkeletonSegment& spec : skeleton.segments()) {
      if (calibration.SegmentIndex(spec.name) < 0) {
        which = " (segment '" + spec.name + "' is not in the calibration)";
        break;
      }
    }
    if (which.empty()) {
      for (const SubjectCalibration::Segment& cal : calibration.segments) {
        if (skeleton.SegmentIndex(cal.name) < 0) {
          which = " (segment '" + cal.name + "' of the calibration is not in the template)";
          break;
        }
      }
    }
    return Status::Error(where + "the calibration has " +
                         std::to_string(calibration.segments.size()) + " segments, the template " +
                         std::to_string(skeleton.num_segments()) + which);
  }
  SkeletonModel model(skeleton, calibration);
  model.segments_.resize(static_cast<size_t>(skeleton.num_segments()));
  for (int s = 0; s < skeleton.num_segments(); ++s) {
    const SkeletonSegment& spec = skeleton.segments()[static_cast<size_t>(s)];
    const SubjectCalibration::Segment& cal = calibration.segments[static_cast<size_t>(s)];
    if (cal.name != spec.name || cal.parent != spec.parent) {
      return Status::Error(where + "segment " + std::to_string(s) + " is '" + spec.name +
                           "' (parent '" + spec.parent + "') in the template but '" + cal.name +
                           "' (parent '" + cal.parent + "') in the calibration");
    }
    Segment& out = model.segments_[static_cast<size_t>(s)];
    out.name = spec.name;
    out.parent = spec.parent_index;
    out.joint_in_segment_mm = cal.joint_in_segment_mm;
    out.rotation_fixed = spec.frame.from_parent;
    out.ik = spec.drive == SegmentDrive::kIk;
    if (out.parent < 0) {
      out.static_parent_from_segment = cal.world_from_segment.rotation;
      continue;
    }
    const SubjectCalibration::Segment& up = calibration.segments[static_cast<size_t>(out.parent)];
    out.joint_in_parent_mm = cal.joint_in_parent_mm;
    out.offset_from_parent_joint_mm = cal.joint_in_parent_mm - up.joint_in_segment_mm;
    out.static_parent_from_segment =
        (up.world_from_segment.rotation.conjugate() * cal.world_from_segment.rotation).normalized();
    model.segments_[static_cast<size_t>(out.parent)].children.push_back(s);
  }
  std::vector<int> marker_count(model.segments_.size(), 0);
  for (const SubjectCalibration::Marker& m : calibration.markers) {
    const int s = skeleton.SegmentIndex(m.segment);
    if (s < 0) {
      return Status::Error(where + "marker '" + m.name + "' is on segment '" + m.segment +
                           "', which the template does not have");
    }
    model.markers_.push_back({m.name, s, m.position_in_segment_mm});
    Segment& seg = model.segments_[static_cast<size_t>(s)];
    seg.end_site_mm += m.position_in_segment_mm - seg.joint_in_segment_mm;
    ++marker_count[static_cast<size_t>(s)];
  }
  for (size_t s = 0; s < model.segments_.size(); ++s) {
    Segment& seg = model.segments_[s];
    if (!seg.children.empty() || marker_count[s] == 0) {
      seg.end_site_mm.setZero();
    } else {
      seg.end_site_mm /= static_cast<double>(marker_count[s]);
    }
  }
  return model;
}

std::vector<int> SkeletonModel::BindLabels(const std::vector<std::string>& labels) const {
  std::vector<int> out(markers_.size(), -1);
  for (size_t m = 0; m < markers_.size(); ++m) {
    for (size_t p = 0; p < labels.size(); ++p) {
      if (labels[p] == markers_[m].name) {
        out[m] = static_cast<int>(p);
        break;
      }
    }
  }
  return out;
}

Rigid3d SkeletonModel::Place(int segment, const Rigid3d* world_from_parent,
                             const Eigen::Vector3d& root_joint_mm,
                             const Eigen::Quaterniond& parent_from_segment,
                             Eigen::Vector3d* joint_mm) const {
  const Segment& seg = segments_[static_cast<size_t>(segment)];
  Eigen::Quaterniond rotation = parent_from_segment;
  *joint_mm = root_joint_mm;
  if (world_from_parent != nullptr) {
    rotation = world_from_parent->rotation * parent_from_segment;
    *joint_mm = *world_from_parent * seg.joint_in_parent_mm;
  }
  rotation.normalize();
  return Rigid3d(rotation, *joint_mm - rotation * seg.joint_in_segment_mm);
}

void SkeletonModel::Forward(const Eigen::Vector3d& root_joint_mm,
                            const std::vector<Eigen::Quaterniond>& parent_from_segment,
                            std::vector<Rigid3d>* world_from_segment,
                            std::vector<Eigen::Vector3d>* joint_mm) const {
  world_from_segment->resize(segments_.size());
  joint_mm->resize(segments_.size());
  for (size_t s = 0; s < segments_.size(); ++s) {
    const int parent = segments_[s].parent;
    (*world_from_segment)[s] =
        Place(static_cast<int>(s),
              parent < 0 ? nullptr : &(*world_from_segment)[static_cast<size_t>(parent)],
              root_joint_mm, parent_from_segment[s], &(*joint_mm)[s]);
  }
}

void SkeletonModel::PoseFromRotations(const Eigen::Vector3d& root_joint_mm,
                                      const std::vector<Eigen::Quaterniond>& parent_from_segment,
                                      SkeletonPose* pose) const {
  pose->segments.resize(segments_.size());
  pose->chains.resize(skeleton_.ik_chains().size());
  pose->num_valid_segments = num_segments();
  for (size_t s = 0; s < segments_.size(); ++s) {
    const int parent = segments_[s].parent;
    SkeletonPose::Segment& out = pose->segments[s];
    out.world_from_segment = Place(
        static_cast<int>(s),
        parent < 0 ? nullptr : &pose->segments[static_cast<size_t>(parent)].world_from_segment,
        root_joint_mm, parent_from_segment[s], &out.joint_mm);
    out.parent_from_segment = parent_from_segment[s].normalized();
    out.valid = true;
    out.local_valid = true;
    out.message.clear();
  }
  for (size_t c = 0; c < skeleton_.ik_chains().size(); ++c) {
    const IkChain& chain = skeleton_.ik_chains()[c];
    SkeletonPose::Chain& out = pose->chains[c];
    const int end = chain.end_index;
    out.end_mm = pose->segments[static_cast<size_t>(end)].joint_mm;
    out.target_mm = out.end_mm;  // The hip sits in its capsule in a rigid model.
    out.middle_mm = chain.segments.size() > 1
                        ? pose->segments[static_cast<size_t>(chain.segments[1])].joint_mm
                        : out.end_mm;
    out.residual_mm = 0;
    out.straight = false;
    out.valid = true;
    out.message.clear();
  }
}

std::optional<Eigen::Vector3d> SkeletonModel::PredictMarker(int marker,
                                                            const SkeletonPose& pose) const {
  if (marker < 0 || marker >= static_cast<int>(markers_.size())) return std::nullopt;
  const Marker& m = markers_[static_cast<size_t>(marker)];
  if (static_cast<size_t>(m.segment) >= pose.segments.size()) return std::nullopt;
  const SkeletonPose::Segment& seg = pose.segments[static_cast<size_t>(m.segment)];
  if (!seg.valid) return std::nullopt;
  return seg.world_from_segment * m.position_in_segment_mm;
}

void ComputeMarkerResiduals(const SkeletonModel& model, const std::vector<int>& point_of_marker,
                            const MarkerTake& take, int64_t frame, const SkeletonPose& pose,
                            MarkerResiduals* out) {
  const size_t n = model.markers().size();
  out->residual_mm.resize(n);
  out->count = 0;
  out->rms_mm = 0;
  out->max_mm = 0;
  out->worst = -1;
  double sum_sq = 0;
  for (size_t m = 0; m < n; ++m) {
    out->residual_mm[m] = std::numeric_limits<double>::quiet_NaN();
    const int point = m < point_of_marker.size() ? point_of_marker[m] : -1;
    if (point < 0 || frame < 0 || frame >= take.num_frames) continue;
    const MarkerTake::Sample& sample = take.at(frame, point);
    if (!sample.valid()) continue;
    const std::optional<Eigen::Vector3d> predicted = model.PredictMarker(static_cast<int>(m), pose);
    if (!predicted) continue;
    const double r = (sample.position_mm.cast<double>() - *predicted).norm();
    out->residual_mm[m] = r;
    ++out->count;
    sum_sq += r * r;
    if (out->worst < 0 || r > out->max_mm) {
      out->max_mm = r;
      out->worst = static_cast<int>(m);
    }
  }
  if (out->count > 0) out->rms_mm = std::sqrt(sum_sq / out->count);
}

}  // namespace mocap
