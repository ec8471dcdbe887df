// SPDX-License-Identifier: Apache-2.0
// SkeletonModel against the template evaluated on a simulated static trial: FK, predicted
// markers, the calibration checks of Create, and the marker residuals.
#include "core/skeleton_model.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "firmware_sim/sim_world.h"
#include "firmware_sim/truth_export.h"

namespace mocap {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

// A static trial of the simulator, the subject calibrated on it, and the template evaluated
// by the test on its own average of the markers (the reference the model must agree with).
struct StaticScenario {
  SkeletonTemplate skeleton;
  MarkerTake static_trial;
  SubjectCalibration calibration;
  // Per template marker (marker_names() order): the mean over the trial, and whether seen.
  std::vector<Eigen::Vector3d> mean_mm;
  std::vector<uint8_t> seen;
  std::vector<Rigid3d> world_from_segment;  // Template evaluated on mean_mm.
  std::vector<Eigen::Vector3d> joint_mm;
};

std::unique_ptr<StaticScenario> MakeStaticScenario(const std::string& skeleton_name) {
  auto out = std::make_unique<StaticScenario>();
  StatusOr<SkeletonTemplate> t = LoadBuiltinSkeletonTemplate(skeleton_name);
  EXPECT_TRUE(t.ok()) << t.message();
  if (!t.ok()) return nullptr;
  out->skeleton = std::move(t).value();
  sim::SimWorldOptions options;
  options.num_cameras = 4;
  options.marker_set = out->skeleton.marker_set();
  auto world = sim::SimWorld::Create(sim::StaticTrialWorldOptions(options, 1.0));
  EXPECT_TRUE(world.ok()) << world.message();
  if (!world.ok()) return nullptr;
  sim::TruthExportOptions export_options;
  export_options.noise_mm = 0.5;  // The averaging is exercised, the sway and noise average out.
  StatusOr<MarkerTake> trial = sim::ExportMarkers(**world, export_options);
  EXPECT_TRUE(trial.ok()) << trial.message();
  if (!trial.ok()) return nullptr;
  out->static_trial = std::move(trial).value();
  StatusOr<SubjectCalibration> cal = CalibrateSubject(out->skeleton, out->static_trial);
  EXPECT_TRUE(cal.ok()) << cal.message();
  if (!cal.ok()) return nullptr;
  out->calibration = std::move(cal).value();

  const std::vector<std::string>& names = out->skeleton.marker_names();
  out->mean_mm.assign(names.size(), Eigen::Vector3d::Zero());
  out->seen.assign(names.size(), 0);
  for (size_t m = 0; m < names.size(); ++m) {
    const auto it =
        std::find(out->static_trial.labels.begin(), out->static_trial.labels.end(), names[m]);
    if (it == out->static_trial.labels.end()) continue;
    const int p = static_cast<int>(it - out->static_trial.labels.begin());
    int count = 0;
    for (int64_t f = 0; f < out->static_trial.num_frames; ++f) {
      const MarkerTake::Sample& s = out->static_trial.at(f, p);
      if (!s.valid()) continue;
      out->mean_mm[m] += s.position_mm.cast<double>();
      ++count;
    }
    if (count > 0) {
      out->mean_mm[m] /= count;
      out->seen[m] = 1;
    }
  }
  SkeletonEvaluator evaluator(out->skeleton);
  evaluator.EvaluatePoints(out->mean_mm, out->seen);
  for (int s = 0; s < out->skeleton.num_segments(); ++s) {
    StatusOr<Rigid3d> pose = evaluator.WorldFromSegment(s);
    StatusOr<Eigen::Vector3d> joint = evaluator.Joint(s);
    EXPECT_TRUE(pose.ok()) << pose.message();
    EXPECT_TRUE(joint.ok()) << joint.message();
    if (!pose.ok() || !joint.ok()) return nullptr;
    out->world_from_segment.push_back(*pose);
    out->joint_mm.push_back(*joint);
  }
  return out;
}

SkeletonModel MakeModel(const StaticScenario& s) {
  StatusOr<SkeletonModel> model = SkeletonModel::Create(s.skeleton, s.calibration);
  EXPECT_TRUE(model.ok()) << model.message();
  return std::move(model).value();
}

int RootOf(const SkeletonTemplate& t) {
  for (int s = 0; s < t.num_segments(); ++s) {
    if (t.segments()[static_cast<size_t>(s)].parent_index < 0) return s;
  }
  return -1;
}

std::vector<Eigen::Quaterniond> StaticRotations(const SkeletonModel& model) {
  std::vector<Eigen::Quaterniond> r;
  for (const SkeletonModel::Segment& seg : model.segments()) {
    r.push_back(seg.static_parent_from_segment);
  }
  return r;
}

// Mean over the static trial of a marker, by name.
Eigen::Vector3d StaticMean(const StaticScenario& s, const std::string& name) {
  return s.mean_mm[static_cast<size_t>(s.skeleton.MarkerIndex(name))];
}

class SkeletonModelOnStaticTrial : public ::testing::TestWithParam<const char*> {};

TEST_P(SkeletonModelOnStaticTrial, StaticRotationsReproduceTheStaticTrial) {
  std::unique_ptr<StaticScenario> s = MakeStaticScenario(GetParam());
  ASSERT_NE(s, nullptr);
  const SkeletonModel model = MakeModel(*s);
  ASSERT_EQ(model.num_segments(), s->skeleton.num_segments());
  const int root = RootOf(s->skeleton);
  ASSERT_GE(root, 0);

  std::vector<Rigid3d> world_from;
  std::vector<Eigen::Vector3d> joints;
  model.Forward(s->joint_mm[static_cast<size_t>(root)], StaticRotations(model), &world_from,
                &joints);
  ASSERT_EQ(world_from.size(), static_cast<size_t>(model.num_segments()));
  double worst_mm = 0, worst_rad = 0;
  for (int seg = 0; seg < model.num_segments(); ++seg) {
    const size_t i = static_cast<size_t>(seg);
    const Rigid3d& truth = s->world_from_segment[i];
    worst_mm = std::max(worst_mm, (world_from[i].translation - truth.translation).norm());
    worst_mm = std::max(worst_mm, (joints[i] - s->joint_mm[i]).norm());
    worst_rad = std::max(worst_rad, world_from[i].rotation.angularDistance(truth.rotation));
  }
  std::printf(
      "%s: FK of the static rotations vs the template on the static trial: %.3g mm, "
      "%.3g rad\n",
      GetParam(), worst_mm, worst_rad);
  EXPECT_LT(worst_mm, 1e-9);
  EXPECT_LT(worst_rad, 1e-9);

  // PoseFromRotations is the same FK, every segment valid; on it every marker is predicted at
  // its mean position in the trial.
  SkeletonPose pose;
  model.PoseFromRotations(s->joint_mm[static_cast<size_t>(root)], StaticRotations(model), &pose);
  ASSERT_EQ(pose.segments.size(), static_cast<size_t>(model.num_segments()));
  EXPECT_EQ(pose.num_valid_segments, model.num_segments());
  ASSERT_FALSE(model.markers().empty());
  double worst_marker_mm = 0;
  for (size_t m = 0; m < model.markers().size(); ++m) {
    const std::optional<Eigen::Vector3d> p = model.PredictMarker(static_cast<int>(m), pose);
    ASSERT_TRUE(p.has_value()) << model.markers()[m].name;
    worst_marker_mm =
        std::max(worst_marker_mm, (*p - StaticMean(*s, model.markers()[m].name)).norm());
  }
  EXPECT_LT(worst_marker_mm, 1e-9);
  // Every marker the template assigns to a segment and the trial saw is in the model, on
  // that segment.
  for (const SkeletonSegment& spec : s->skeleton.segments()) {
    for (const std::string& name : spec.markers) {
      const auto it = std::find_if(model.markers().begin(), model.markers().end(),
                                   [&](const SkeletonModel::Marker& m) { return m.name == name; });
      ASSERT_NE(it, model.markers().end()) << name;
      EXPECT_EQ(model.segment(it->segment).name, spec.name) << name;
    }
  }
  EXPECT_EQ(model.PredictMarker(-1, pose), std::nullopt);
  EXPECT_EQ(model.PredictMarker(static_cast<int>(model.markers().size()), pose), std::nullopt);
}

TEST_P(SkeletonModelOnStaticTrial, JointsAndOffsetsMatchTheTemplateEvaluation) {
  std::unique_ptr<StaticScenario> s = MakeStaticScenario(GetParam());
  ASSERT_NE(s, nullptr);
  const SkeletonModel model = MakeModel(*s);
  for (int seg = 0; seg < model.num_segments(); ++seg) {
    const size_t i = static_cast<size_t>(seg);
    const SkeletonModel::Segment& m = model.segment(seg);
    const SkeletonSegment& spec = s->skeleton.segments()[i];
    EXPECT_EQ(m.name, spec.name);
    EXPECT_EQ(m.parent, spec.parent_index) << spec.name;
    EXPECT_EQ(m.ik, spec.drive == SegmentDrive::kIk) << spec.name;
    EXPECT_EQ(m.rotation_fixed, spec.frame.from_parent) << spec.name;
    const Rigid3d& world_from = s->world_from_segment[i];
    EXPECT_LT((m.joint_in_segment_mm - world_from.Inverse() * s->joint_mm[i]).norm(), 1e-9)
        << spec.name;
    if (m.parent < 0) {
      EXPECT_LT(m.static_parent_from_segment.angularDistance(world_from.rotation), 1e-12);
      EXPECT_TRUE(m.offset_from_parent_joint_mm.isZero());
      continue;
    }
    const size_t p = static_cast<size_t>(m.parent);
    const Rigid3d& parent_from = s->world_from_segment[p];
    EXPECT_LT((m.joint_in_parent_mm - parent_from.Inverse() * s->joint_mm[i]).norm(), 1e-9)
        << spec.name;
    // The BVH offset: this joint seen from the parent's joint, in the parent's axes.
    const Eigen::Vector3d offset =
        parent_from.rotation.conjugate() * (s->joint_mm[i] - s->joint_mm[p]);
    EXPECT_LT((m.offset_from_parent_joint_mm - offset).norm(), 1e-9) << spec.name;
    EXPECT_LT(m.static_parent_from_segment.angularDistance(parent_from.rotation.conjugate() *
                                                           world_from.rotation),
              1e-12)
        << spec.name;
    EXPECT_NE(std::find(model.segment(m.parent).children.begin(),
                        model.segment(m.parent).children.end(), seg),
              model.segment(m.parent).children.end())
        << spec.name;
  }
  // A leaf's End Site: the mean of its markers relative to its joint, in its axes.
  for (int seg = 0; seg < model.num_segments(); ++seg) {
    const SkeletonModel::Segment& m = model.segment(seg);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (const std::string& name : s->skeleton.segments()[static_cast<size_t>(seg)].markers) {
      sum += StaticMean(*s, name);
      ++count;
    }
    if (!m.children.empty() || count == 0) {
      EXPECT_TRUE(m.end_site_mm.isZero()) << m.name;
      continue;
    }
    const Eigen::Vector3d expected =
        s->world_from_segment[static_cast<size_t>(seg)].rotation.conjugate() *
        (sum / count - s->joint_mm[static_cast<size_t>(seg)]);
    EXPECT_LT((m.end_site_mm - expected).norm(), 1e-9) << m.name;
  }
}

// With any rotations, FK keeps each joint fixed in its parent and the local rotations are the
// ones given: checked on the output alone, against the definition in skeleton_model.h.
TEST_P(SkeletonModelOnStaticTrial, ForwardHoldsTheHierarchyForRandomRotations) {
  std::unique_ptr<StaticScenario> s = MakeStaticScenario(GetParam());
  ASSERT_NE(s, nullptr);
  const SkeletonModel model = MakeModel(*s);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Quaterniond> r(static_cast<size_t>(model.num_segments()));
  for (auto& q : r) q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
  const Eigen::Vector3d root_mm(120, -340, 910);
  std::vector<Rigid3d> world_from;
  std::vector<Eigen::Vector3d> joints;
  model.Forward(root_mm, r, &world_from, &joints);
  SkeletonPose pose;
  model.PoseFromRotations(root_mm, r, &pose);
  for (int seg = 0; seg < model.num_segments(); ++seg) {
    const size_t i = static_cast<size_t>(seg);
    const SkeletonModel::Segment& m = model.segment(seg);
    EXPECT_LT((world_from[i] * m.joint_in_segment_mm - joints[i]).norm(), 1e-9) << m.name;
    if (m.parent < 0) {
      EXPECT_LT((joints[i] - root_mm).norm(), 1e-12);
      EXPECT_LT(world_from[i].rotation.angularDistance(r[i]), 1e-12);
    } else {
      const Rigid3d& up = world_from[static_cast<size_t>(m.parent)];
      EXPECT_LT((up * m.joint_in_parent_mm - joints[i]).norm(), 1e-9) << m.name;
      EXPECT_LT((up.rotation.conjugate() * world_from[i].rotation).angularDistance(r[i]), 1e-12)
          << m.name;
    }
    EXPECT_LT((pose.segments[i].joint_mm - joints[i]).norm(), 1e-12) << m.name;
    EXPECT_LT(pose.segments[i].world_from_segment.rotation.angularDistance(world_from[i].rotation),
              1e-12);
    EXPECT_LT(pose.segments[i].parent_from_segment.angularDistance(r[i]), 1e-12);
    EXPECT_TRUE(pose.segments[i].valid && pose.segments[i].local_valid);
  }
  // The chains of a rigid model: end and middle are the FK joints, the hip in its capsule.
  ASSERT_EQ(pose.chains.size(), s->skeleton.ik_chains().size());
  for (size_t c = 0; c < pose.chains.size(); ++c) {
    const IkChain& chain = s->skeleton.ik_chains()[c];
    EXPECT_TRUE(pose.chains[c].valid);
    EXPECT_LT((pose.chains[c].end_mm - joints[static_cast<size_t>(chain.end_index)]).norm(), 1e-12);
    EXPECT_LT((pose.chains[c].middle_mm - joints[static_cast<size_t>(chain.segments[1])]).norm(),
              1e-12);
    EXPECT_EQ(pose.chains[c].residual_mm, 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Templates, SkeletonModelOnStaticTrial,
                         ::testing::Values("ballet72", "superandre30"));

TEST(SkeletonModel, MismatchedCalibrationNamesTheSegment) {
  std::unique_ptr<StaticScenario> s = MakeStaticScenario("ballet72");
  ASSERT_NE(s, nullptr);
  SubjectCalibration cal = s->calibration;
  cal.segments[static_cast<size_t>(cal.SegmentIndex("l_shank"))].name = "l_shin";
  EXPECT_THAT(SkeletonModel::Create(s->skeleton, cal).message(),
              AllOf(HasSubstr("'l_shank'"), HasSubstr("'l_shin'"), HasSubstr("ballet72")));

  cal = s->calibration;
  cal.segments.erase(cal.segments.begin() + cal.SegmentIndex("r_forearm"));
  EXPECT_THAT(SkeletonModel::Create(s->skeleton, cal).message(), HasSubstr("'r_forearm'"));

  cal = s->calibration;
  cal.segments.push_back(cal.segments.back());
  cal.segments.back().name = "tail";
  EXPECT_THAT(SkeletonModel::Create(s->skeleton, cal).message(), HasSubstr("'tail'"));

  cal = s->calibration;
  cal.segments[static_cast<size_t>(cal.SegmentIndex("head"))].parent = "spine5";
  EXPECT_THAT(SkeletonModel::Create(s->skeleton, cal).message(),
              AllOf(HasSubstr("'head'"), HasSubstr("'spine5'"), HasSubstr("'neck'")));

  cal = s->calibration;
  ASSERT_FALSE(cal.markers.empty());
  cal.markers[0].segment = "wing";
  EXPECT_THAT(SkeletonModel::Create(s->skeleton, cal).message(),
              AllOf(HasSubstr("'wing'"), HasSubstr("'" + cal.markers[0].name + "'")));

  // A calibration of another template does not fit.
  std::unique_ptr<StaticScenario> other = MakeStaticScenario("superandre30");
  ASSERT_NE(other, nullptr);
  EXPECT_FALSE(SkeletonModel::Create(s->skeleton, other->calibration).ok());
}

// A take whose markers are exactly where `pose` puts them (the model's markers, in order).
MarkerTake TakeOfPose(const SkeletonModel& model, const SkeletonPose& pose, int64_t frames) {
  MarkerTake take;
  take.rate_hz = 100;
  for (const SkeletonModel::Marker& m : model.markers()) take.labels.push_back(m.name);
  take.Resize(frames);
  for (int64_t f = 0; f < frames; ++f) {
    for (size_t m = 0; m < model.markers().size(); ++m) {
      MarkerTake::Sample& sample = take.at(f, static_cast<int>(m));
      sample.position_mm = model.PredictMarker(static_cast<int>(m), pose)->cast<float>();
      sample.residual_mm = 0.2f;
    }
  }
  return take;
}

TEST(SkeletonModel, ResidualsOfAShiftedSegmentAreTheShift) {
  std::unique_ptr<StaticScenario> s = MakeStaticScenario("ballet72");
  ASSERT_NE(s, nullptr);
  const SkeletonModel model = MakeModel(*s);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  std::vector<Eigen::Quaterniond> r = StaticRotations(model);
  for (auto& q : r) q = q * Eigen::Quaterniond(1.0, u(rng), u(rng), u(rng)).normalized();
  SkeletonPose pose;
  model.PoseFromRotations(Eigen::Vector3d(300, 200, 950), r, &pose);
  // The take lists the markers in reverse, with an unrelated point in front: binding by label.
  MarkerTake take = TakeOfPose(model, pose, 3);
  MarkerTake shuffled;
  shuffled.rate_hz = take.rate_hz;
  shuffled.labels = {"EXTRA"};
  for (int p = take.num_points() - 1; p >= 0; --p) {
    shuffled.labels.push_back(take.labels[static_cast<size_t>(p)]);
  }
  shuffled.Resize(take.num_frames);
  for (int64_t f = 0; f < take.num_frames; ++f) {
    shuffled.at(f, 0).position_mm = Eigen::Vector3f(1, 2, 3);
    shuffled.at(f, 0).residual_mm = 0;
    for (int p = 0; p < take.num_points(); ++p) {
      shuffled.at(f, take.num_points() - p) = take.at(f, p);
    }
  }
  const std::vector<int> point_of_marker = model.BindLabels(shuffled.labels);
  ASSERT_EQ(point_of_marker.size(), model.markers().size());
  for (size_t m = 0; m < point_of_marker.size(); ++m) {
    EXPECT_EQ(point_of_marker[m], static_cast<int>(model.markers().size() - m));
  }

  const int shifted = model.skeleton().SegmentIndex("l_shank");
  ASSERT_GE(shifted, 0);
  const Eigen::Vector3d shift_mm(3.0, -4.0, 12.0);  // 13 mm.
  SkeletonPose moved = pose;
  moved.segments[static_cast<size_t>(shifted)].world_from_segment.translation += shift_mm;
  MarkerResiduals res;
  ComputeMarkerResiduals(model, point_of_marker, shuffled, 1, moved, &res);
  ASSERT_EQ(res.residual_mm.size(), model.markers().size());
  int on_segment = 0;
  // Float storage of the take rounds positions by ~3e-5 mm.
  constexpr double kFloatMm = 1e-3;
  for (size_t m = 0; m < model.markers().size(); ++m) {
    if (model.markers()[m].segment == shifted) {
      EXPECT_NEAR(res.residual_mm[m], shift_mm.norm(), kFloatMm) << model.markers()[m].name;
      ++on_segment;
    } else {
      EXPECT_NEAR(res.residual_mm[m], 0.0, kFloatMm) << model.markers()[m].name;
    }
  }
  ASSERT_GT(on_segment, 0);
  const int n = static_cast<int>(model.markers().size());
  EXPECT_EQ(res.count, n);
  EXPECT_NEAR(res.max_mm, 13.0, kFloatMm);
  ASSERT_GE(res.worst, 0);
  EXPECT_EQ(model.markers()[static_cast<size_t>(res.worst)].segment, shifted);
  EXPECT_NEAR(res.rms_mm, 13.0 * std::sqrt(static_cast<double>(on_segment) / n), kFloatMm);

  // Missing samples, a marker the take does not have, and a segment the pose has not solved
  // give NaN and are not counted; the frame out of range gives nothing.
  const int drop_marker = 0;
  const int drop_point = point_of_marker[static_cast<size_t>(drop_marker)];
  shuffled.at(1, drop_point).residual_mm = -1;
  std::vector<int> unbound = point_of_marker;
  unbound[1] = -1;
  const int invalid_segment = model.skeleton().SegmentIndex("head");
  moved.segments[static_cast<size_t>(invalid_segment)].valid = false;
  ComputeMarkerResiduals(model, unbound, shuffled, 1, moved, &res);
  int expected_count = 0;
  for (size_t m = 0; m < model.markers().size(); ++m) {
    const bool gone = m == 0 || m == 1 || model.markers()[m].segment == invalid_segment;
    EXPECT_EQ(std::isnan(res.residual_mm[m]), gone) << model.markers()[m].name;
    if (!gone) ++expected_count;
  }
  EXPECT_EQ(res.count, expected_count);
  EXPECT_LT(res.count, n - 2);
  ComputeMarkerResiduals(model, point_of_marker, shuffled, 3, moved, &res);
  EXPECT_EQ(res.count, 0);
  EXPECT_EQ(res.worst, -1);
  EXPECT_EQ(res.rms_mm, 0.0);
  for (double v : res.residual_mm) EXPECT_TRUE(std::isnan(v));
  EXPECT_EQ(model.PredictMarker(
                static_cast<int>(std::find_if(model.markers().begin(), model.markers().end(),
                                              [&](const SkeletonModel::Marker& m) {
                                                return m.segment == invalid_segment;
                                              }) -
                                 model.markers().begin()),
                moved),
            std::nullopt);
}

}  // namespace
}  // namespace mocap
