// SPDX-License-Identifier: Apache-2.0
// `mocap solve` end to end on simulated takes with known truth (`mocap sim export`): the BVH read
// back and its joints against the simulator's joint centres, the CSV and TRC outputs, the
// comparison with superandre30, both solvers against the truth (joint centres, joint rotations,
// the hip where the simulator shifts it), missing markers, and the errors on bad input.
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/skeleton_compare.h"
#include "common/temp_dir.h"
#include "common/y_up_take.h"
#include "core/bvh.h"
#include "core/skeleton_template.h"
#include "core/trc.h"
#include "firmware_sim/sim_world.h"
#include "firmware_sim/truth_export.h"

namespace mocap::apps {
namespace {

using ::mocap::test::TempDir;
using ::testing::HasSubstr;

// A simulated take, its static trial and the true joint centres as files.
struct Files {
  std::string take, static_trial, truth_joints;
};

Files Export(const TempDir& dir, const std::string& motion, double seconds, double noise_mm,
             const std::string& gaps = "none") {
  SimExportOptions exported;
  exported.motion = motion;
  exported.seconds = seconds;
  exported.noise_mm = noise_mm;
  exported.gaps = gaps;
  exported.seed = 3;
  exported.quiet = true;
  exported.out_path = dir.File(motion + ".c3d");
  exported.static_path = dir.File("static.c3d");
  exported.truth_trc_path = dir.File(motion + "_joints.trc");
  EXPECT_EQ(RunSimExport(exported), 0);
  return {exported.out_path, exported.static_path, exported.truth_trc_path};
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

// World positions of every joint of a BVH frame (forward kinematics of the file itself).
std::vector<Eigen::Vector3d> BvhJointPositions(const BvhFile& bvh, size_t frame) {
  std::vector<Eigen::Vector3d> position;
  BvhForwardKinematics(bvh.joints, bvh.motion.frames[frame], &position);
  return position;
}

// `mocap solve` of the exported take into `bvh_path`, quietly.
SolveOptions Options(const Files& files, const std::string& bvh_path) {
  SolveOptions solve;
  solve.in_path = files.take;
  solve.static_path = files.static_trial;
  solve.out_path = bvh_path;
  solve.quiet = true;
  return solve;
}

int IndexOf(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

TEST(SolveCommand, SeedSolverWritesBvhCsvTrcThatMatchTheTruth) {
  TempDir dir;
  const Files files = Export(dir, "grand_battement", 2.0, 0.5);
  SolveOptions solve = Options(files, dir.File("dance.bvh"));
  solve.trc_path = dir.File("dance.trc");
  solve.report_path = dir.File("report.json");
  solve.subject_path = dir.File("subject.toml");
  solve.quiet = true;
  ASSERT_EQ(RunSolve(solve), 0);

  // The BVH, read back as an animation tool would (Y up, cm: the defaults).
  StatusOr<BvhFile> bvh = ReadBvh(solve.out_path);
  ASSERT_TRUE(bvh.ok()) << bvh.message();
  StatusOr<SkeletonTemplate> ballet = LoadBuiltinSkeletonTemplate("ballet72");
  ASSERT_TRUE(ballet.ok());
  ASSERT_EQ(bvh->joints.size(), ballet->segments().size());
  for (size_t j = 0; j < bvh->joints.size(); ++j) {
    const SkeletonSegment& segment = ballet->segments()[j];
    EXPECT_EQ(bvh->joints[j].name, segment.name);
    EXPECT_EQ(bvh->joints[j].parent, segment.parent_index) << segment.name;
  }
  StatusOr<MarkerTake> truth = ReadTrc(files.truth_joints);
  ASSERT_TRUE(truth.ok()) << truth.message();
  ASSERT_EQ(static_cast<int64_t>(bvh->motion.frames.size()), truth->num_frames);
  EXPECT_NEAR(bvh->motion.frame_time_s, 1.0 / 120.0, 1e-9);
  // The file's own FK against the simulator's joint centres, on the honest default (markers on
  // skin, 0.5 mm noise). Ankles and the pelvis come straight from markers: the pelvis and the
  // standing ankle within 1.9 mm, the kicking leg's ankle within 5.7 mm (its markers ride on
  // skin that the kick moves); the hips within the simulator's hip shift (<= 6 mm) and the skin;
  // wrists within 7 mm: the file's fixed bones put the wrist where the arm reaches, and with the
  // arm held straight out the solved wrist (from its markers) is beyond that by the arm chain's
  // residual. Knees and elbows are the seed's (in front of the anatomical joint), not compared.
  // Bounds: the measured figures (test output) with 25 % margin.
  std::map<std::string, double> limit_mm = {{"pelvis", 1.25 * 1.43}, {"l_foot", 1.25 * 5.68},
                                            {"r_foot", 1.25 * 1.91}, {"l_hand", 1.25 * 6.86},
                                            {"r_hand", 1.25 * 6.39}, {"l_thigh", 1.25 * 6.91},
                                            {"r_thigh", 1.25 * 1.85}};
  std::map<std::string, double> worst_mm;
  for (size_t f = 0; f < bvh->motion.frames.size(); ++f) {
    const std::vector<Eigen::Vector3d> joints = BvhJointPositions(*bvh, f);
    for (const auto& [name, limit] : limit_mm) {
      const int j = ballet->SegmentIndex(name);
      const int t = IndexOf(truth->labels, name);
      ASSERT_GE(j, 0);
      ASSERT_GE(t, 0);
      const double e = (joints[static_cast<size_t>(j)] -
                        truth->at(static_cast<int64_t>(f), t).position_mm.cast<double>())
                           .norm();
      worst_mm[name] = std::max(worst_mm[name], e);
    }
  }
  for (const auto& [name, limit] : limit_mm) {
    std::printf("BVH %-8s within %.2f mm of the true joint centre\n", name.c_str(), worst_mm[name]);
    EXPECT_LT(worst_mm[name], limit) << name;
  }

  // The CSV: one row per frame, the angle columns of every segment in ZXY, the chains' hip
  // residuals and the marker residuals.
  const std::vector<std::string> csv = ReadLines(dir.File("dance_angles.csv"));
  ASSERT_EQ(static_cast<int64_t>(csv.size()), truth->num_frames + 1);
  const std::vector<std::string> header = SplitCsv(csv[0]);
  EXPECT_EQ(header[0], "frame");
  EXPECT_EQ(header[1], "time_s");
  for (const char* column : {"pelvis_z_deg", "l_shank_x_deg", "r_foot_y_deg", "l_leg_residual_mm",
                             "r_arm_residual_mm", "marker_rms_mm", "marker_max_mm"}) {
    EXPECT_GE(IndexOf(header, column), 0) << column;
  }
  EXPECT_EQ(header.size(), 2 + 3 * ballet->segments().size() + ballet->ik_chains().size() + 2);
  for (size_t r = 1; r < csv.size(); ++r) EXPECT_EQ(SplitCsv(csv[r]).size(), header.size()) << r;

  // The TRC: the markers and one joint centre per segment; the kicking foot's joint centre is
  // the simulator's ankle within what its skin markers allow (measured 7.12 mm).
  StatusOr<MarkerTake> trc = ReadTrc(solve.trc_path);
  ASSERT_TRUE(trc.ok()) << trc.message();
  EXPECT_EQ(static_cast<size_t>(trc->num_points()), 72 + ballet->segments().size());
  const int foot = IndexOf(trc->labels, "l_foot_jc");
  ASSERT_GE(foot, 0);
  const int true_foot = IndexOf(truth->labels, "l_foot");
  double worst_foot_mm = 0;
  for (int64_t f = 0; f < trc->num_frames; ++f) {
    worst_foot_mm = std::max(
        worst_foot_mm,
        (trc->at(f, foot).position_mm - truth->at(f, true_foot).position_mm).cast<double>().norm());
  }
  std::printf("TRC l_foot_jc within %.2f mm of the true ankle\n", worst_foot_mm);
  EXPECT_LT(worst_foot_mm, 1.25 * 7.12);

  // The report: the seed's hip leaves its capsule in this dance; the subject file reads back.
  std::ifstream report_file(solve.report_path);
  const nlohmann::json report = nlohmann::json::parse(report_file);
  EXPECT_EQ(report["solver"], "seed");
  EXPECT_EQ(report["frames"], truth->num_frames);
  double hip_residual = 0;
  for (const auto& chain : report["chains"]) {
    if (chain["chain"] == "l_leg" || chain["chain"] == "r_leg") {
      hip_residual = std::max(hip_residual, chain["residual_max_mm"].get<double>());
    }
  }
  EXPECT_GT(hip_residual, 0.5);
  EXPECT_TRUE(report["unsolved"].empty());
  EXPECT_TRUE(LoadSubjectCalibration(solve.subject_path).ok());
}

// Another studio's Y-up C3D (Y_SCREEN "+Y") of the same motion: solved in the project's Z up,
// not lying on its back; the BVH (Y up for animation tools) has the joint rotations and joint
// positions of the same take given Z up, and the hips stand where the simulator's are.
TEST(SolveCommand, YUpTakeSolvesLikeTheSameTakeGivenZUp) {
  TempDir dir;
  const Files files = Export(dir, "grand_battement", 1.0, 0.5);
  Files y_up = files;
  y_up.take = dir.File("dance_y.c3d");
  y_up.static_trial = dir.File("static_y.c3d");
  test::WriteAsYUpC3d(files.take, y_up.take);
  test::WriteAsYUpC3d(files.static_trial, y_up.static_trial);
  SolveOptions z_solve = Options(files, dir.File("z.bvh"));
  z_solve.trc_path = dir.File("z.trc");
  SolveOptions y_solve = Options(y_up, dir.File("y.bvh"));
  y_solve.trc_path = dir.File("y.trc");
  ASSERT_EQ(RunSolve(z_solve), 0);
  ASSERT_EQ(RunSolve(y_solve), 0);

  const StatusOr<BvhFile> z_bvh = ReadBvh(z_solve.out_path);
  const StatusOr<BvhFile> y_bvh = ReadBvh(y_solve.out_path);
  ASSERT_TRUE(z_bvh.ok()) << z_bvh.message();
  ASSERT_TRUE(y_bvh.ok()) << y_bvh.message();
  ASSERT_EQ(y_bvh->joints.size(), z_bvh->joints.size());
  for (size_t j = 0; j < z_bvh->joints.size(); ++j) {
    EXPECT_EQ(y_bvh->joints[j].name, z_bvh->joints[j].name);
    EXPECT_LE((y_bvh->joints[j].offset_mm - z_bvh->joints[j].offset_mm).norm(), 1e-6);
  }
  ASSERT_EQ(y_bvh->motion.frames.size(), z_bvh->motion.frames.size());
  StatusOr<MarkerTake> truth = ReadTrc(files.truth_joints);
  ASSERT_TRUE(truth.ok()) << truth.message();
  const int true_pelvis = IndexOf(truth->labels, "pelvis");
  ASSERT_GE(true_pelvis, 0);
  std::vector<std::string> joint_names;
  for (const BvhJoint& joint : y_bvh->joints) joint_names.push_back(joint.name);
  const int bvh_pelvis = IndexOf(joint_names, "pelvis");
  ASSERT_GE(bvh_pelvis, 0);
  double worst_deg = 0, worst_mm = 0, worst_pelvis_mm = 0;
  for (size_t f = 0; f < z_bvh->motion.frames.size(); ++f) {
    const BvhPose& a = z_bvh->motion.frames[f];
    const BvhPose& b = y_bvh->motion.frames[f];
    for (size_t j = 0; j < a.parent_from_joint.size(); ++j) {
      worst_deg = std::max(
          worst_deg, a.parent_from_joint[j].angularDistance(b.parent_from_joint[j]) * 180.0 / M_PI);
    }
    const std::vector<Eigen::Vector3d> za = BvhJointPositions(*z_bvh, f);
    const std::vector<Eigen::Vector3d> yb = BvhJointPositions(*y_bvh, f);
    for (size_t j = 0; j < za.size(); ++j) worst_mm = std::max(worst_mm, (za[j] - yb[j]).norm());
    // Hips up: the BVH's pelvis (read back from Y up into our Z-up world) is the true pelvis.
    const Eigen::Vector3d pelvis =
        truth->at(static_cast<int64_t>(f), true_pelvis).position_mm.cast<double>();
    ASSERT_GT(pelvis.z(), 700.0) << "the simulator's pelvis stands";
    worst_pelvis_mm =
        std::max(worst_pelvis_mm, (yb[static_cast<size_t>(bvh_pelvis)] - pelvis).norm());
  }
  std::printf(
      "Y-up take against Z-up: joint rotations within %.2g deg, joints within %.2g mm; "
      "pelvis within %.2f mm of the truth\n",
      worst_deg, worst_mm, worst_pelvis_mm);
  EXPECT_LE(worst_deg, 1e-6);
  EXPECT_LE(worst_mm, 1e-6);
  EXPECT_LT(worst_pelvis_mm, 1.25 * 1.43);  // Measured on the honest default (markers on skin).
  // The joint angles and the markers with joint centres (Z-up TRC) are the same files.
  EXPECT_EQ(ReadLines(dir.File("y_angles.csv")), ReadLines(dir.File("z_angles.csv")));
  EXPECT_EQ(ReadLines(y_solve.trc_path).size(), ReadLines(z_solve.trc_path).size());
  const std::vector<std::string> y_trc = ReadLines(y_solve.trc_path);
  const std::vector<std::string> z_trc = ReadLines(z_solve.trc_path);
  for (size_t i = 1; i < z_trc.size() && i < y_trc.size(); ++i) {
    ASSERT_EQ(y_trc[i], z_trc[i]) << "TRC line " << i + 1;  // Line 1 holds the file name.
  }
}

TEST(SolveCommand, CompareSolvesBothSkeletonsAndReportsTheirDifferences) {
  TempDir dir;
  const Files files = Export(dir, "grand_battement", 2.0, 0.5);
  SolveOptions solve = Options(files, dir.File("dance.bvh"));
  solve.report_path = dir.File("report.json");
  solve.compare = "superandre30";
  solve.quiet = true;
  ASSERT_EQ(RunSolve(solve), 0);
  std::ifstream report_file(solve.report_path);
  const nlohmann::json report = nlohmann::json::parse(report_file);
  const nlohmann::json& compare = report["compare"];
  EXPECT_EQ(compare["first"], "ballet72");
  EXPECT_EQ(compare["second"], "superandre30");
  // Segments of both skeletons: the limbs, pelvis and head.
  std::map<std::string, double> mean_deg;
  for (const auto& r : compare["joint_rotations"]) {
    mean_deg[r["segment"].get<std::string>()] = r["mean_deg"].get<double>();
    EXPECT_EQ(r["frames"], 240) << r["segment"];
  }
  for (const char* segment : {"pelvis", "l_thigh", "r_shank", "l_foot", "l_upper_arm"}) {
    ASSERT_EQ(mean_deg.count(segment), 1u) << segment;
    // Two models of one body: their joint rotations agree to degrees, not tens of degrees.
    EXPECT_LT(mean_deg[segment], 15.0) << segment;
  }
  // The conventional model pins the hip: its end effector never leaves its place in the pelvis.
  for (const auto& chain : compare["second_chains"]) {
    if (chain["chain"] == "l_leg") {
      EXPECT_LT(chain["shift_max_mm"].get<double>(), 1e-6);
    }
  }
  EXPECT_GT(compare["first_residuals"]["samples"].get<int64_t>(), 240 * 60);
}

// The measure: on grand_battement, where the simulator moves the hip off its place in
// the pelvis, the seed's ballet72 hip (IK from the ankle, free to leave its capsule) tracks the
// true hip better than superandre30's hip pinned at a fixed offset.
TEST(SolveTruth, Ballet72HipTracksTheShiftedHipBetterThanTheFixedOffsetHip) {
  sim::SimWorldOptions options;
  options.motion = "grand_battement";
  options.seconds = 4.0;
  options.num_cameras = 4;
  auto static_world = sim::SimWorld::Create(sim::StaticTrialWorldOptions(options, 1.0));
  auto world = sim::SimWorld::Create(options);
  ASSERT_TRUE(static_world.ok() && world.ok());
  sim::TruthExportOptions noise;
  noise.noise_mm = 0.3;
  StatusOr<MarkerTake> static_trial = sim::ExportMarkers(**static_world, noise);
  noise.seed = 9;
  StatusOr<MarkerTake> take = sim::ExportMarkers(**world, noise);
  StatusOr<MarkerTake> joints = sim::ExportJointCenters(**world);
  StatusOr<sim::SegmentPoseTake> poses = sim::ExportSegmentPoses(**world);
  StatusOr<sim::SegmentPoseTake> static_poses = sim::ExportSegmentPoses(**static_world);
  ASSERT_TRUE(static_trial.ok() && take.ok() && joints.ok() && poses.ok() && static_poses.ok());
  const std::vector<std::array<double, 2>> shift = TrueHipShift(*poses, *static_poses);
  double max_shift = 0;
  for (const auto& s : shift) max_shift = std::max({max_shift, s[0], s[1]});
  ASSERT_GT(max_shift, 4.0);  // The simulator does shift the hip.

  std::map<std::string, PointError> hip;
  std::map<std::string, double> rotation_mean_deg;
  for (const char* skeleton_name : {"ballet72", "superandre30"}) {
    StatusOr<SkeletonTemplate> skeleton = LoadBuiltinSkeletonTemplate(skeleton_name);
    ASSERT_TRUE(skeleton.ok());
    StatusOr<SubjectCalibration> calibration = CalibrateSubject(*skeleton, *static_trial);
    ASSERT_TRUE(calibration.ok()) << calibration.message();
    StatusOr<SkeletonModel> model = SkeletonModel::Create(*skeleton, *calibration);
    ASSERT_TRUE(model.ok()) << model.message();
    for (const char* solver_name : {"seed", "optimize"}) {
      auto solver = MakeSkeletonSolver(solver_name, *skeleton, *calibration);
      ASSERT_TRUE(solver.ok()) << solver.message();
      StatusOr<SkeletonMotion> motion = SolveTake(**solver, *take);
      ASSERT_TRUE(motion.ok()) << motion.message();
      const std::string key = std::string(skeleton_name) + "/" + solver_name;
      hip[key] = HipErrorWhereShifted(*model, *motion, *joints, shift, 2.0);
      double sum = 0;
      int n = 0;
      for (const RotationError& r :
           CompareRotations(RotationsOfMotion(*model, *motion),
                            RotationsOfTruth(*poses, *static_poses), EulerOrder::kZXY)) {
        sum += r.mean_deg;
        ++n;
        // Every segment's joint rotation within degrees of the truth (the seed's shank turns
        // with its knee, which is in front of the anatomical one; superandre30's forearm axis
        // is built from other markers than the simulator's).
        EXPECT_LT(r.mean_deg, 15.0) << key << " " << r.segment;
      }
      rotation_mean_deg[key] = sum / n;
      std::printf(
          "%-22s hip error where the true hip is shifted > 2 mm: %.2f mean / %.2f max mm "
          "(%lld hip-frames); joint rotations %.2f deg mean\n",
          key.c_str(), hip[key].mean_mm, hip[key].max_mm, static_cast<long long>(hip[key].frames),
          rotation_mean_deg[key]);
      ASSERT_GT(hip[key].frames, 50);
    }
  }
  EXPECT_LT(hip["ballet72/seed"].mean_mm, hip["superandre30/seed"].mean_mm);
  EXPECT_LT(hip["ballet72/seed"].max_mm, hip["superandre30/seed"].max_mm);
  // The pinned hip is off by about the shift itself.
  EXPECT_GT(hip["superandre30/seed"].max_mm, 0.8 * max_shift);
}

TEST(SolveCommand, OptimizerKeepsSolvingThroughOcclusionGapsAndSaysWhere) {
  TempDir dir;
  const Files files = Export(dir, "pirouette", 2.0, 0.5, "occlusion");
  for (const char* solver : {"seed", "optimize"}) {
    SolveOptions solve = Options(files, dir.File(std::string(solver) + ".bvh"));
    solve.report_path = dir.File(std::string(solver) + ".json");
    solve.solver = solver;
    solve.quiet = true;
    ASSERT_EQ(RunSolve(solve), 0) << solver;
    std::ifstream report_file(solve.report_path);
    const nlohmann::json report = nlohmann::json::parse(report_file);
    int64_t unsolved = 0;
    for (const auto& u : report["unsolved"]) {
      unsolved += u["frames"].get<int64_t>();
      EXPECT_THAT(u["reason"].get<std::string>(), HasSubstr(u["segment"].get<std::string>()));
    }
    std::printf("%s: %lld segment-frames not solved in an occluded pirouette\n", solver,
                static_cast<long long>(unsolved));
    StatusOr<BvhFile> bvh = ReadBvh(solve.out_path);
    ASSERT_TRUE(bvh.ok()) << bvh.message();
    StatusOr<MarkerTake> truth = ReadTrc(files.truth_joints);
    ASSERT_TRUE(truth.ok());
    // The pelvis stays on the truth in every frame of the file (the BVH has no holes).
    const int pelvis = IndexOf(truth->labels, "pelvis");
    double worst = 0;
    for (size_t f = 0; f < bvh->motion.frames.size(); ++f) {
      worst =
          std::max(worst, (BvhJointPositions(*bvh, f)[0] -
                           truth->at(static_cast<int64_t>(f), pelvis).position_mm.cast<double>())
                              .norm());
    }
    EXPECT_LT(worst, 10.0) << solver;
  }
}

// The seed's angles: x, y, z columns in the CSV; in the default Y-up BVH the channels
// Xrotation Zrotation Yrotation (-X, Y, -Z: core/skeleton_export_test.cc checks the values).
TEST(SolveCommand, EulerSeedWritesTheSeedsAnglesAndMatchingChannels) {
  TempDir dir;
  const Files files = Export(dir, "walk", 1.0, 0.0);
  SolveOptions solve = Options(files, dir.File("walk.bvh"));
  solve.euler = "seed";
  solve.quiet = true;
  ASSERT_EQ(RunSolve(solve), 0);
  StatusOr<BvhFile> bvh = ReadBvh(solve.out_path);
  ASSERT_TRUE(bvh.ok()) << bvh.message();
  for (const BvhJoint& joint : bvh->joints) EXPECT_EQ(joint.order, EulerOrder::kXZY);
  const std::vector<std::string> header = SplitCsv(ReadLines(dir.File("walk_angles.csv"))[0]);
  EXPECT_GE(IndexOf(header, "l_thigh_x_deg"), 0);
  EXPECT_LT(IndexOf(header, "l_thigh_x_deg"), IndexOf(header, "l_thigh_z_deg"));
}

TEST(SolveCommand, BadInputGivesOneLineErrorsNamingTheCulprit) {
  TempDir dir;
  SolveOptions solve;
  solve.in_path = dir.File("in.c3d");
  solve.static_path = dir.File("static.c3d");
  solve.out_path = dir.File("out.txt");
  EXPECT_THAT(solve.Check().message(), HasSubstr(".bvh"));
  solve.out_path = dir.File("out.bvh");
  solve.euler = "ABC";
  EXPECT_THAT(solve.Check().message(), HasSubstr("--euler"));
  solve.euler = "ZXY";
  solve.solver = "magic";
  EXPECT_THAT(solve.Check().message(), HasSubstr("--solver"));
  solve.solver = "seed";
  solve.static_path.clear();
  EXPECT_THAT(solve.Check().message(), HasSubstr("--static"));

  // A user's template naming a marker the marker set does not have.
  const Files files = Export(dir, "walk", 0.5, 0.0);
  StatusOr<SkeletonTemplate> ballet = LoadBuiltinSkeletonTemplate("ballet72");
  ASSERT_TRUE(ballet.ok());
  std::ifstream in(std::string(MOCAP_SOURCE_DIR) + "/data/skeletons/ballet72.toml");
  std::stringstream text;
  text << in.rdbuf();
  std::string toml = text.str();
  const size_t at = toml.find("LKNM");
  ASSERT_NE(at, std::string::npos);
  toml.replace(at, 4, "LKNX");
  const std::string user_template = dir.File("mine.toml");
  std::ofstream(user_template) << toml;
  solve.in_path = files.take;
  solve.static_path = files.static_trial;
  solve.skeleton = user_template;
  solve.quiet = true;
  testing::internal::CaptureStderr();
  EXPECT_EQ(RunSolve(solve), 1);
  const std::string error = testing::internal::GetCapturedStderr();
  EXPECT_THAT(error, HasSubstr("LKNX"));
  EXPECT_THAT(error, HasSubstr("segment"));
  EXPECT_EQ(std::count(error.begin(), error.end(), '\n'), 1) << error;
}

}  // namespace
}  // namespace mocap::apps
