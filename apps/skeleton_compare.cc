// SPDX-License-Identifier: Apache-2.0
#include "apps/skeleton_compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <utility>

#include "triangulation/skeleton_fit.h"

namespace mocap::apps {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

int IndexOf(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

// The joint rotation parent^T * segment of `r` at (frame, s) after mapping every frame into the
// reference skeleton's axes; false when unknown. `map` holds per segment R_static^T R_ref_static.
bool MappedJointRotation(const SegmentRotations& r, const std::vector<Eigen::Quaterniond>& map,
                         int64_t frame, int s, int parent, Eigen::Quaterniond* out) {
  if (!r.valid[r.Index(frame, s)]) return false;
  const Eigen::Quaterniond seg =
      r.world_from_segment[r.Index(frame, s)] * map[static_cast<size_t>(s)];
  if (parent < 0) {
    *out = seg;
    return true;
  }
  if (!r.valid[r.Index(frame, parent)]) return false;
  const Eigen::Quaterniond up =
      r.world_from_segment[r.Index(frame, parent)] * map[static_cast<size_t>(parent)];
  *out = up.conjugate() * seg;
  return true;
}

// Mean, RMS and max of point distances, into a PointError.
struct DistanceStats {
  double sum = 0, sum_sq = 0, max = 0;
  int64_t count = 0;
  void Add(double d) {
    sum += d;
    sum_sq += d * d;
    max = std::max(max, d);
    ++count;
  }
  void Into(PointError* e) const {
    e->frames = count;
    e->max_mm = max;
    if (count == 0) return;
    e->mean_mm = sum / static_cast<double>(count);
    e->rms_mm = std::sqrt(sum_sq / static_cast<double>(count));
  }
};

}  // namespace

StatusOr<std::unique_ptr<SkeletonSolver>> MakeSkeletonSolver(
    const std::string& name, const SkeletonTemplate& skeleton,
    const SubjectCalibration& calibration) {
  if (name == "seed") {
    auto solver = SeedSkeletonSolver::Create(skeleton, calibration);
    if (!solver.ok()) return solver.status();
    return std::unique_ptr<SkeletonSolver>(std::move(solver).value());
  }
  if (name == "optimize") {
    auto solver = OptimizingSkeletonSolver::Create(skeleton, calibration);
    if (!solver.ok()) return solver.status();
    return std::unique_ptr<SkeletonSolver>(std::move(solver).value());
  }
  return Status::Error("unknown solver '" + name + "' (seed or optimize)");
}

StatusOr<std::unique_ptr<SkeletonSubject>> MakeSkeletonSubject(const std::string& skeleton,
                                                               const std::string& solver,
                                                               const MarkerTake& static_trial,
                                                               const std::string& static_path,
                                                               const std::string& option) {
  auto subject = std::make_unique<SkeletonSubject>();
  StatusOr<SkeletonTemplate> loaded = LoadBuiltinSkeletonTemplate(skeleton);
  if (!loaded.ok()) return Status::Error(option + " " + skeleton + ": " + loaded.message());
  subject->skeleton = std::move(loaded).value();
  StatusOr<SubjectCalibration> calibration = CalibrateSubject(subject->skeleton, static_trial);
  if (!calibration.ok()) {
    return Status::Error(static_path + ": skeleton " + subject->skeleton.name() + ": " +
                         calibration.message());
  }
  subject->calibration = std::move(calibration).value();
  StatusOr<SkeletonModel> model = SkeletonModel::Create(subject->skeleton, subject->calibration);
  if (!model.ok()) return model.status();
  subject->model = std::make_unique<SkeletonModel>(std::move(model).value());
  auto made = MakeSkeletonSolver(solver, subject->skeleton, subject->calibration);
  if (!made.ok()) return made.status();
  subject->solver = std::move(made).value();
  return subject;
}

SegmentRotations RotationsOfMotion(const SkeletonModel& model, const SkeletonMotion& motion) {
  SegmentRotations out;
  for (const SkeletonModel::Segment& s : model.segments()) {
    out.segments.push_back(s.name);
    out.parents.push_back(s.parent);
  }
  for (const SubjectCalibration::Segment& s : model.calibration().segments) {
    out.static_world_from_segment.push_back(s.world_from_segment.rotation);
  }
  out.num_frames = static_cast<int64_t>(motion.frames.size());
  out.world_from_segment.resize(static_cast<size_t>(out.num_frames) * out.segments.size());
  out.valid.assign(out.world_from_segment.size(), 0);
  for (int64_t f = 0; f < out.num_frames; ++f) {
    const SkeletonPose& pose = motion.frames[static_cast<size_t>(f)];
    for (int s = 0; s < out.num_segments() && s < static_cast<int>(pose.segments.size()); ++s) {
      const SkeletonPose::Segment& seg = pose.segments[static_cast<size_t>(s)];
      out.world_from_segment[out.Index(f, s)] = seg.world_from_segment.rotation;
      out.valid[out.Index(f, s)] = seg.valid ? 1 : 0;
    }
  }
  return out;
}

SegmentRotations RotationsOfTruth(const sim::SegmentPoseTake& take,
                                  const sim::SegmentPoseTake& static_trial) {
  SegmentRotations out;
  out.segments = take.segments;
  out.parents = take.parents;
  out.num_frames = take.num_frames;
  out.world_from_segment.resize(static_cast<size_t>(take.num_frames) * take.segments.size());
  out.valid.assign(out.world_from_segment.size(), 1);
  for (int64_t f = 0; f < take.num_frames; ++f) {
    for (int s = 0; s < take.num_segments(); ++s) {
      out.world_from_segment[out.Index(f, s)] = take.WorldFromSegment(f, s).rotation;
    }
  }
  // The mean rotation of the static trial per segment (quaternions on one hemisphere, summed and
  // normalised: exact enough for the sway of a standing subject).
  for (int s = 0; s < take.num_segments(); ++s) {
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();
    Eigen::Quaterniond first = Eigen::Quaterniond::Identity();
    for (int64_t f = 0; f < static_trial.num_frames && s < static_trial.num_segments(); ++f) {
      const Eigen::Quaterniond q = static_trial.WorldFromSegment(f, s).rotation;
      if (f == 0) first = q;
      sum += (q.dot(first) < 0 ? -1.0 : 1.0) * q.coeffs();
    }
    Eigen::Quaterniond mean = first;
    if (sum.norm() > 0) mean.coeffs() = sum.normalized();
    out.static_world_from_segment.push_back(mean);
  }
  return out;
}

std::vector<RotationError> CompareRotations(const SegmentRotations& estimate,
                                            const SegmentRotations& reference, EulerOrder order) {
  // For every estimate segment, its counterpart in the reference, and the static map.
  const int n = estimate.num_segments();
  std::vector<int> ref_of(static_cast<size_t>(n), -1);
  std::vector<Eigen::Quaterniond> est_map(static_cast<size_t>(n), Eigen::Quaterniond::Identity());
  std::vector<Eigen::Quaterniond> ref_map(static_cast<size_t>(reference.num_segments()),
                                          Eigen::Quaterniond::Identity());
  for (int s = 0; s < n; ++s) {
    const int r = IndexOf(reference.segments, estimate.segments[static_cast<size_t>(s)]);
    ref_of[static_cast<size_t>(s)] = r;
    if (r < 0) continue;
    est_map[static_cast<size_t>(s)] =
        estimate.static_world_from_segment[static_cast<size_t>(s)].conjugate() *
        reference.static_world_from_segment[static_cast<size_t>(r)];
  }
  const int64_t frames = std::min(estimate.num_frames, reference.num_frames);
  std::vector<RotationError> out;
  for (int s = 0; s < n; ++s) {
    const int r = ref_of[static_cast<size_t>(s)];
    if (r < 0) continue;
    // The parent in both skeletons must be the same segment for the joint rotation to mean the
    // same thing; otherwise compare world orientations.
    int est_parent = estimate.parents[static_cast<size_t>(s)];
    int ref_parent = reference.parents[static_cast<size_t>(r)];
    if (est_parent >= 0 && ref_parent >= 0 &&
        estimate.segments[static_cast<size_t>(est_parent)] !=
            reference.segments[static_cast<size_t>(ref_parent)]) {
      est_parent = -1;
      ref_parent = -1;
    }
    if (est_parent < 0 || ref_parent < 0) est_parent = ref_parent = -1;
    RotationError e;
    e.segment = estimate.segments[static_cast<size_t>(s)];
    EulerAngles est_hint, ref_hint;
    bool hinted = false;
    double sum = 0;
    for (int64_t f = 0; f < frames; ++f) {
      Eigen::Quaterniond est, ref;
      if (!MappedJointRotation(estimate, est_map, f, s, est_parent, &est)) continue;
      if (!MappedJointRotation(reference, ref_map, f, r, ref_parent, &ref)) continue;
      const double angle = est.angularDistance(ref) * kDegPerRad;
      // Each side continuous over the take (its previous frame as the hint), the first frame
      // unhinted; differences wrapped to (-180, 180] deg so a 2 pi step between the two
      // branches is not counted.
      const EulerAngles ea = hinted ? DecomposeRotation(est.toRotationMatrix(), order, est_hint)
                                    : DecomposeRotation(est.toRotationMatrix(), order);
      const EulerAngles ra = hinted ? DecomposeRotation(ref.toRotationMatrix(), order, ref_hint)
                                    : DecomposeRotation(ref.toRotationMatrix(), order);
      est_hint = ea;
      ref_hint = ra;
      hinted = true;
      const auto wrapped = [](double a) { return std::abs(std::remainder(a, 2 * M_PI)); };
      e.mean_abs_euler_deg += Eigen::Vector3d(wrapped(ea.first_rad - ra.first_rad),
                                              wrapped(ea.second_rad - ra.second_rad),
                                              wrapped(ea.third_rad - ra.third_rad)) *
                              kDegPerRad;
      sum += angle;
      e.max_deg = std::max(e.max_deg, angle);
      ++e.frames;
    }
    if (e.frames > 0) {
      e.mean_deg = sum / static_cast<double>(e.frames);
      e.mean_abs_euler_deg /= static_cast<double>(e.frames);
    }
    out.push_back(e);
  }
  return out;
}

std::vector<PointError> CompareJointCentres(const SkeletonModel& model,
                                            const SkeletonMotion& motion,
                                            const MarkerTake& reference) {
  std::vector<PointError> out;
  for (int s = 0; s < model.num_segments(); ++s) {
    const std::string& name = model.segment(s).name;
    int point = IndexOf(reference.labels, name);
    if (point < 0) point = IndexOf(reference.labels, name + "_jc");
    if (point < 0) continue;
    PointError e;
    e.segment = name;
    DistanceStats stats;
    const int64_t frames =
        std::min<int64_t>(reference.num_frames, static_cast<int64_t>(motion.frames.size()));
    for (int64_t f = 0; f < frames; ++f) {
      const SkeletonPose::Segment& seg =
          motion.frames[static_cast<size_t>(f)].segments[static_cast<size_t>(s)];
      const MarkerTake::Sample& sample = reference.at(f, point);
      if (!seg.valid || !sample.valid()) continue;
      stats.Add((seg.joint_mm - sample.position_mm.cast<double>()).norm());
    }
    stats.Into(&e);
    out.push_back(e);
  }
  return out;
}

std::vector<std::array<double, 2>> TrueHipShift(const sim::SegmentPoseTake& poses,
                                                const sim::SegmentPoseTake& static_poses) {
  std::vector<std::array<double, 2>> out(static_cast<size_t>(poses.num_frames), {0.0, 0.0});
  const int pelvis = IndexOf(poses.segments, "pelvis");
  const char* hips[2] = {"l_thigh", "r_thigh"};
  for (int side = 0; side < 2; ++side) {
    const int hip = IndexOf(poses.segments, hips[side]);
    if (pelvis < 0 || hip < 0 || static_poses.num_frames == 0) continue;
    Eigen::Vector3d static_in_pelvis = Eigen::Vector3d::Zero();
    for (int64_t f = 0; f < static_poses.num_frames; ++f) {
      static_in_pelvis += static_poses.WorldFromSegment(f, pelvis).Inverse() *
                          static_poses.WorldFromSegment(f, hip).translation;
    }
    static_in_pelvis /= static_cast<double>(static_poses.num_frames);
    for (int64_t f = 0; f < poses.num_frames; ++f) {
      out[static_cast<size_t>(f)][static_cast<size_t>(side)] =
          (poses.WorldFromSegment(f, pelvis).Inverse() *
               poses.WorldFromSegment(f, hip).translation -
           static_in_pelvis)
              .norm();
    }
  }
  return out;
}

PointError HipErrorWhereShifted(const SkeletonModel& model, const SkeletonMotion& motion,
                                const MarkerTake& truth,
                                const std::vector<std::array<double, 2>>& shift,
                                double min_shift_mm) {
  PointError out;
  out.segment = "hips";
  const char* hips[2] = {"l_thigh", "r_thigh"};
  DistanceStats stats;
  for (int side = 0; side < 2; ++side) {
    const int s = model.skeleton().SegmentIndex(hips[side]);
    const int point = IndexOf(truth.labels, hips[side]);
    if (s < 0 || point < 0) continue;
    for (size_t f = 0;
         f < motion.frames.size() && f < shift.size() && static_cast<int64_t>(f) < truth.num_frames;
         ++f) {
      if (shift[f][static_cast<size_t>(side)] <= min_shift_mm) continue;
      const SkeletonPose::Segment& seg = motion.frames[f].segments[static_cast<size_t>(s)];
      const MarkerTake::Sample& sample = truth.at(static_cast<int64_t>(f), point);
      if (!seg.valid || !sample.valid()) continue;
      stats.Add((seg.joint_mm - sample.position_mm.cast<double>()).norm());
    }
  }
  stats.Into(&out);
  return out;
}

ResidualSummary SummariseResiduals(const SkeletonModel& model, const SkeletonMotion& motion,
                                   const MarkerTake& take) {
  ResidualSummary out;
  const std::vector<int> point_of_marker = model.BindLabels(take.labels);
  out.frames.resize(motion.frames.size());
  double sum_sq = 0;
  for (size_t f = 0; f < motion.frames.size(); ++f) {
    MarkerResiduals& r = out.frames[f];
    ComputeMarkerResiduals(model, point_of_marker, take, static_cast<int64_t>(f), motion.frames[f],
                           &r);
    sum_sq += r.rms_mm * r.rms_mm * r.count;
    out.samples += r.count;
    if (r.count > 0 && r.max_mm > out.max_mm) {
      out.max_mm = r.max_mm;
      out.worst_marker = model.markers()[static_cast<size_t>(r.worst)].name;
      out.worst_row = static_cast<int64_t>(f);
    }
  }
  if (out.samples > 0) out.rms_mm = std::sqrt(sum_sq / static_cast<double>(out.samples));
  return out;
}

std::vector<ChainBehaviour> DescribeChains(const SkeletonModel& model,
                                           const SkeletonMotion& motion) {
  std::vector<ChainBehaviour> out;
  const std::vector<IkChain>& chains = model.skeleton().ik_chains();
  for (size_t c = 0; c < chains.size(); ++c) {
    ChainBehaviour b;
    b.chain = chains[c].name;
    const int end = chains[c].end_index;
    const int parent = model.segment(end).parent;
    if (parent < 0) continue;
    // The end joint's static place in its parent's frame: the capsule.
    const Eigen::Vector3d capsule = model.segment(end).joint_in_parent_mm;
    double residual_sum = 0, shift_sum = 0;
    for (const SkeletonPose& pose : motion.frames) {
      if (c >= pose.chains.size()) continue;
      const SkeletonPose::Chain& chain = pose.chains[c];
      const SkeletonPose::Segment& up = pose.segments[static_cast<size_t>(parent)];
      if (!chain.valid || !up.valid) continue;
      ++b.frames;
      residual_sum += chain.residual_mm;
      b.residual_max_mm = std::max(b.residual_max_mm, chain.residual_mm);
      b.straight_frames += chain.straight ? 1 : 0;
      const double shift = (up.world_from_segment.Inverse() * chain.end_mm - capsule).norm();
      shift_sum += shift;
      b.shift_max_mm = std::max(b.shift_max_mm, shift);
    }
    if (b.frames > 0) {
      b.residual_mean_mm = residual_sum / static_cast<double>(b.frames);
      b.shift_mean_mm = shift_sum / static_cast<double>(b.frames);
    }
    out.push_back(b);
  }
  return out;
}

SkeletonComparison CompareSkeletons(const SkeletonModel& first_model,
                                    const SkeletonMotion& first_motion,
                                    const SkeletonModel& second_model,
                                    const SkeletonMotion& second_motion, const MarkerTake& take,
                                    EulerOrder order) {
  SkeletonComparison out;
  out.first = first_model.skeleton().name();
  out.second = second_model.skeleton().name();
  out.first_frame = take.first_frame;
  out.rotations = CompareRotations(RotationsOfMotion(second_model, second_motion),
                                   RotationsOfMotion(first_model, first_motion), order);
  out.joints =
      CompareJointCentres(second_model, second_motion, JointCentreTake(first_model, first_motion));
  out.first_residuals = SummariseResiduals(first_model, first_motion, take);
  out.second_residuals = SummariseResiduals(second_model, second_motion, take);
  out.first_chains = DescribeChains(first_model, first_motion);
  out.second_chains = DescribeChains(second_model, second_motion);
  return out;
}

std::string FormatComparison(const SkeletonComparison& c) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%s against %s, segments in both:\n", c.second.c_str(),
                c.first.c_str());
  out += line;
  out +=
      "  segment        joint rotation (deg) mean / max   |Euler diff| mean (deg)   joint "
      "centre (mm) mean / max\n";
  for (const RotationError& r : c.rotations) {
    const PointError* p = nullptr;
    for (const PointError& j : c.joints) {
      if (j.segment == r.segment) p = &j;
    }
    std::snprintf(line, sizeof line, "  %-14s %8.2f / %8.2f            %6.2f %6.2f %6.2f",
                  r.segment.c_str(), r.mean_deg, r.max_deg, r.mean_abs_euler_deg[0],
                  r.mean_abs_euler_deg[1], r.mean_abs_euler_deg[2]);
    out += line;
    if (p != nullptr) {
      std::snprintf(line, sizeof line, "      %8.2f / %8.2f", p->mean_mm, p->max_mm);
      out += line;
    }
    out += '\n';
  }
  for (int k = 0; k < 2; ++k) {
    const ResidualSummary& r = k == 0 ? c.first_residuals : c.second_residuals;
    std::snprintf(line, sizeof line,
                  "%s: marker residual RMS %.2f mm, max %.2f mm (%s, frame %lld), %lld samples\n",
                  (k == 0 ? c.first : c.second).c_str(), r.rms_mm, r.max_mm,
                  r.worst_row < 0 ? "none" : r.worst_marker.c_str(),
                  static_cast<long long>(r.worst_row < 0 ? 0 : r.worst_row + c.first_frame),
                  static_cast<long long>(r.samples));
    out += line;
    for (const ChainBehaviour& b : k == 0 ? c.first_chains : c.second_chains) {
      std::snprintf(line, sizeof line,
                    "  %-6s end off its target %.2f mean / %.2f max mm (straight in %lld of "
                    "%lld frames); off its static place %.2f mean / %.2f max mm\n",
                    b.chain.c_str(), b.residual_mean_mm, b.residual_max_mm,
                    static_cast<long long>(b.straight_frames), static_cast<long long>(b.frames),
                    b.shift_mean_mm, b.shift_max_mm);
      out += line;
    }
  }
  return out;
}

}  // namespace mocap::apps
