// SPDX-License-Identifier: Apache-2.0
// Tests of the BVH writer and reader: forward kinematics of a random 22-joint body through a
// write and read in every channel order, Y up or not; the channel conventions checked on
// hand-computed values; a hand-written file; errors that name the line.
#include "core/bvh.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/temp_dir.h"
#include "core/marker_set.h"

namespace mocap {
namespace {

using ::mocap::test::ReadText;
using ::mocap::test::TempDir;
using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;

// The project's body (core/marker_set.h kBodySegmentNames) as a tree.
constexpr int kBodyParents[22] = {-1, 0,  1,  2,  3,  4, 5, 6,  5,  5,  8,
                                  9,  10, 11, 12, 13, 0, 0, 16, 17, 18, 19};

Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
}

Eigen::Vector3d RandomVector(std::mt19937& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

std::vector<BvhJoint> RandomBody(std::mt19937& rng, EulerOrder order) {
  std::vector<BvhJoint> joints(kBodySegmentNames.size());
  for (size_t j = 0; j < joints.size(); ++j) {
    joints[j].name = std::string(kBodySegmentNames[j]);
    joints[j].parent = kBodyParents[j];
    joints[j].offset_mm = RandomVector(rng, -400.0, 400.0);
    joints[j].order = order;
  }
  joints[0].has_position = true;
  for (size_t leaf : {7, 14, 15, 20, 21}) joints[leaf].end_site_mm = RandomVector(rng, -150, 150);
  return joints;
}

// Random poses; every tenth frame puts some joints at gimbal lock of `order` (in our axes,
// which are the file's only without y_up: either way the writer must cope).
BvhMotion RandomMotion(std::mt19937& rng, const std::vector<BvhJoint>& joints, int frames,
                       EulerOrder order) {
  BvhMotion motion;
  motion.frame_time_s = 1.0 / 120.0;
  for (int f = 0; f < frames; ++f) {
    BvhPose pose;
    for (size_t j = 0; j < joints.size(); ++j) {
      pose.translation_mm.push_back(joints[j].has_position ? RandomVector(rng, -3000, 3000)
                                                           : Eigen::Vector3d::Zero());
      Eigen::Quaterniond q = RandomRotation(rng);
      if (f % 10 == 0 && j % 3 == 0) {
        std::uniform_real_distribution<double> angle(-kPi, kPi);
        q = Eigen::Quaterniond(
            ComposeRotation({angle(rng), (j % 2 ? 1 : -1) * kPi / 2, angle(rng)}, order));
      }
      pose.parent_from_joint.push_back(q);
    }
    motion.frames.push_back(std::move(pose));
  }
  return motion;
}

// World positions of every joint origin and of every end site (zero end sites skipped).
struct Positions {
  std::map<std::string, Eigen::Vector3d> joint_mm, end_site_mm;
};

Positions ForwardKinematics(const std::vector<BvhJoint>& joints, const BvhPose& pose) {
  Positions out;
  std::vector<Eigen::Isometry3d> world_from_joint(joints.size());
  for (size_t j = 0; j < joints.size(); ++j) {
    const BvhJoint& joint = joints[j];
    Eigen::Isometry3d parent_from_joint = Eigen::Isometry3d::Identity();
    parent_from_joint.translation() = joint.has_position ? pose.translation_mm[j] : joint.offset_mm;
    parent_from_joint.linear() = pose.parent_from_joint[j].normalized().toRotationMatrix();
    world_from_joint[j] =
        joint.parent < 0 ? parent_from_joint
                         : world_from_joint[static_cast<size_t>(joint.parent)] * parent_from_joint;
    out.joint_mm[joint.name] = world_from_joint[j].translation();
    if (!joint.end_site_mm.isZero()) {
      out.end_site_mm[joint.name] = world_from_joint[j] * joint.end_site_mm;
    }
  }
  return out;
}

double MaxDistance(const std::map<std::string, Eigen::Vector3d>& a,
                   const std::map<std::string, Eigen::Vector3d>& b,
                   const Eigen::Matrix3d& b_from_a = Eigen::Matrix3d::Identity()) {
  if (a.size() != b.size()) return 1e300;
  double worst = 0.0;
  for (const auto& [name, p] : a) {
    const auto it = b.find(name);
    if (it == b.end()) return 1e300;
    worst = std::max(worst, (b_from_a * p - it->second).norm());
  }
  return worst;
}

class BvhRoundTrip : public ::testing::TestWithParam<std::tuple<EulerOrder, bool>> {};

TEST_P(BvhRoundTrip, ForwardKinematicsOfTheReadFileMatchesTheWrittenPoses) {
  const auto [order, y_up] = GetParam();
  TempDir dir;
  std::mt19937 rng(static_cast<uint32_t>(11 + static_cast<int>(order) * 2 + (y_up ? 1 : 0)));
  const std::vector<BvhJoint> joints = RandomBody(rng, order);
  const BvhMotion motion = RandomMotion(rng, joints, 100, order);
  for (const char* units : {"mm", "cm", "m"}) {
    const BvhOptions options{units, y_up};
    const std::string path = dir.File(std::string("body_") + units + ".bvh");
    const Status written = WriteBvh(path, joints, motion, options);
    ASSERT_TRUE(written.ok()) << written.message();
    EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
    const StatusOr<BvhFile> read = ReadBvh(path, options);
    ASSERT_TRUE(read.ok()) << read.message();
    ASSERT_EQ(read->joints.size(), joints.size());
    ASSERT_EQ(read->motion.frames.size(), motion.frames.size());
    EXPECT_DOUBLE_EQ(read->motion.frame_time_s, motion.frame_time_s);

    // The same tree, by name (the file lists joints depth first, not in our order).
    std::map<std::string, const BvhJoint*> by_name;
    for (const BvhJoint& j : read->joints) by_name[j.name] = &j;
    for (const BvhJoint& j : joints) {
      ASSERT_TRUE(by_name.count(j.name)) << j.name;
      const BvhJoint& r = *by_name[j.name];
      EXPECT_EQ(r.parent < 0 ? std::string() : read->joints[static_cast<size_t>(r.parent)].name,
                j.parent < 0 ? std::string() : joints[static_cast<size_t>(j.parent)].name);
      EXPECT_LT((r.offset_mm - j.offset_mm).norm(), 1e-7) << j.name;
      EXPECT_LT((r.end_site_mm - j.end_site_mm).norm(), 1e-7) << j.name;
      EXPECT_EQ(r.has_position, j.has_position);
      EXPECT_EQ(r.order, j.order);
    }
    double worst = 0.0;
    for (size_t f = 0; f < motion.frames.size(); ++f) {
      const Positions expected = ForwardKinematics(joints, motion.frames[f]);
      const Positions actual = ForwardKinematics(read->joints, read->motion.frames[f]);
      worst = std::max({worst, MaxDistance(expected.joint_mm, actual.joint_mm),
                        MaxDistance(expected.end_site_mm, actual.end_site_mm)});
    }
    EXPECT_LT(worst, 1e-6) << "units " << units;
    std::printf("%s %s %s: max FK difference %.2e mm over %zu frames\n",
                std::string(EulerOrderName(order)).c_str(), y_up ? "Y up" : "Z up", units, worst,
                motion.frames.size());
  }
}

INSTANTIATE_TEST_SUITE_P(AllOrders, BvhRoundTrip,
                         ::testing::Combine(::testing::ValuesIn(kAllEulerOrders.begin(),
                                                                kAllEulerOrders.end()),
                                            ::testing::Bool()),
                         [](const auto& param_info) {
                           return std::string(EulerOrderName(std::get<0>(param_info.param))) +
                                  (std::get<1>(param_info.param) ? "_YUp" : "_ZUp");
                         });

// The lines of a file, split into words.
std::vector<std::vector<std::string>> Words(const std::string& text) {
  std::vector<std::vector<std::string>> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream words(line);
    std::vector<std::string> w;
    for (std::string word; words >> word;) w.push_back(word);
    lines.push_back(w);
  }
  return lines;
}

// Conventions checked on values computed by hand: the Y-up mapping (x, y, z) -> (x, z, -y),
// units, channel names and a rotation about our vertical axis.
TEST(BvhWrite, ChannelsFollowTheDocumentedConventions) {
  TempDir dir;
  std::vector<BvhJoint> joints(2);
  joints[0] = {"hips", -1, {10.0, 20.0, 30.0}, EulerOrder::kZXY, true, {0, 0, 0}};
  joints[1] = {"leg", 0, {0.0, 0.0, -400.0}, EulerOrder::kZXY, false, {0.0, 40.0, 0.0}};
  BvhMotion motion;
  BvhPose pose;
  pose.translation_mm = {{1000.0, 2000.0, 900.0}, {0, 0, 0}};
  pose.parent_from_joint = {
      Eigen::Quaterniond(Eigen::AngleAxisd(30.0 * kPi / 180, Eigen::Vector3d::UnitZ())),
      Eigen::Quaterniond(Eigen::AngleAxisd(-45.0 * kPi / 180, Eigen::Vector3d::UnitX()))};
  motion.frames = {pose};

  const std::string z_up = dir.File("z_up.bvh");
  ASSERT_TRUE(WriteBvh(z_up, joints, motion, {"mm", false}).ok());
  std::vector<std::vector<std::string>> w = Words(ReadText(z_up));
  using V = std::vector<std::string>;
  EXPECT_EQ(w[0], V{"HIERARCHY"});
  EXPECT_EQ(w[1], (V{"ROOT", "hips"}));
  EXPECT_EQ(w[3], (V{"OFFSET", "10", "20", "30"}));
  EXPECT_EQ(w[4], (V{"CHANNELS", "6", "Xposition", "Yposition", "Zposition", "Zrotation",
                     "Xrotation", "Yrotation"}));
  EXPECT_EQ(w[5], (V{"JOINT", "leg"}));
  EXPECT_EQ(w[7], (V{"OFFSET", "0", "0", "-400"}));
  EXPECT_EQ(w[8], (V{"CHANNELS", "3", "Zrotation", "Xrotation", "Yrotation"}));
  EXPECT_EQ(w[9], (V{"End", "Site"}));
  EXPECT_EQ(w[11], (V{"OFFSET", "0", "40", "0"}));
  EXPECT_EQ(w[12], V{"}"});
  EXPECT_EQ(w[13], V{"}"});
  EXPECT_EQ(w[14], V{"}"});
  EXPECT_EQ(w[15], V{"MOTION"});
  EXPECT_EQ(w[16], (V{"Frames:", "1"}));
  EXPECT_EQ(w[17][0] + " " + w[17][1], "Frame Time:");
  EXPECT_NEAR(std::stod(w[17][2]), 1.0 / 120, 1e-15);
  EXPECT_EQ(w[18], (V{"1000", "2000", "900", "30", "0", "0", "0", "-45", "0"}));

  // Y up, in cm: positions (x, z, -y) / 10; our vertical Z is the file's Y, so the turn
  // about Z is a Yrotation; our X stays X.
  const std::string y_up = dir.File("y_up.bvh");
  ASSERT_TRUE(WriteBvh(y_up, joints, motion, {"cm", true}).ok());
  w = Words(ReadText(y_up));
  EXPECT_EQ(w[3], (V{"OFFSET", "1", "3", "-2"}));
  EXPECT_EQ(w[7], (V{"OFFSET", "0", "-40", "0"}));
  EXPECT_EQ(w[11], (V{"OFFSET", "0", "0", "-4"}));
  EXPECT_EQ(w[18], (V{"100", "90", "-200", "0", "0", "30", "0", "-45", "0"}));
}

TEST(BvhWrite, AngleCurvesDoNotWrapOrFlip) {
  TempDir dir;
  std::vector<BvhJoint> joints(1);
  joints[0] = {"root", -1, {0, 0, 0}, EulerOrder::kZXY, true, {0, 0, 100}};
  BvhMotion motion;
  for (int f = 0; f < 200; ++f) {  // 3 deg per frame about the vertical: 597 deg at the end.
    BvhPose pose;
    pose.translation_mm = {{0, 0, 0}};
    pose.parent_from_joint = {
        Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
                           Eigen::AngleAxisd(3.0 * f * kPi / 180, Eigen::Vector3d::UnitZ()))};
    motion.frames.push_back(pose);
  }
  const std::string path = dir.File("spin.bvh");
  ASSERT_TRUE(WriteBvh(path, joints, motion, {"cm", true}).ok());
  const auto w = Words(ReadText(path));
  size_t first = 0;
  while (first < w.size() && (w[first].empty() || w[first][0] != "Frame")) ++first;
  ASSERT_EQ(w.size(), first + 1 + 200);
  for (int f = 0; f < 200; ++f) {
    const std::vector<std::string>& v = w[first + 1 + static_cast<size_t>(f)];
    ASSERT_EQ(v.size(), 6u);
    // Y up, ZXY = Rz Rx Ry: our vertical turn (applied first to child vectors) is the file's
    // Yrotation, the last channel; the tilt about X is the Xrotation in the middle.
    EXPECT_NEAR(std::stod(v[3]), 0.0, 1e-9);
    EXPECT_NEAR(std::stod(v[4]), 0.3 * 180 / kPi, 1e-8);
    EXPECT_NEAR(std::stod(v[5]), 3.0 * f, 1e-8) << "frame " << f;
  }
}

TEST(BvhRead, YUpFileReadAsZUpIsTheRotatedWorld) {
  TempDir dir;
  std::mt19937 rng(40);
  const std::vector<BvhJoint> joints = RandomBody(rng, EulerOrder::kYXZ);
  const BvhMotion motion = RandomMotion(rng, joints, 5, EulerOrder::kYXZ);
  const std::string path = dir.File("body.bvh");
  ASSERT_TRUE(WriteBvh(path, joints, motion, {"cm", true}).ok());
  const StatusOr<BvhFile> raw = ReadBvh(path, {"mm", false});  // No conversion at all.
  ASSERT_TRUE(raw.ok()) << raw.message();
  Eigen::Matrix3d file_from_world;
  file_from_world << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // (x, y, z) -> (x, z, -y).
  for (size_t f = 0; f < motion.frames.size(); ++f) {
    const Positions ours = ForwardKinematics(joints, motion.frames[f]);
    const Positions file = ForwardKinematics(raw->joints, raw->motion.frames[f]);
    EXPECT_LT(MaxDistance(ours.joint_mm, file.joint_mm, 0.1 * file_from_world), 1e-7);
    EXPECT_LT(MaxDistance(ours.end_site_mm, file.end_site_mm, 0.1 * file_from_world), 1e-7);
  }
}

// Written by hand, in the layout of the CMU database files (tabs, CRLF, a name with a space).
constexpr char kMinimalBvh[] =
    "HIERARCHY\r\n"
    "ROOT Hips\r\n"
    "{\r\n"
    "\tOFFSET 1.0 2.0 3.0\r\n"
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n"
    "\tJOINT Left Up Leg\r\n"
    "\t{\r\n"
    "\t\tOFFSET 0 10 0\r\n"
    "\t\tCHANNELS 3 Xrotation Yrotation Zrotation\r\n"
    "\t\tEnd Site\r\n"
    "\t\t{\r\n"
    "\t\t\tOFFSET 0 5 0\r\n"
    "\t\t}\r\n"
    "\t}\r\n"
    "}\r\n"
    "MOTION\r\n"
    "Frames:\t2\r\n"
    "Frame Time: 0.5\r\n"
    "0 0 0 0 0 0 0 0 0\r\n"
    "10 20 30 90 0 0 90 0 0\r\n"
    "\r\n";

TEST(BvhRead, HandWrittenFileGivesTheExpectedJointsAndPoses) {
  TempDir dir;
  const std::string path = dir.Write("minimal.bvh", kMinimalBvh);
  const StatusOr<BvhFile> read = ReadBvh(path, {"cm", false});
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->joints.size(), 2u);
  const BvhJoint& hips = read->joints[0];
  const BvhJoint& leg = read->joints[1];
  EXPECT_EQ(hips.name, "Hips");
  EXPECT_EQ(hips.parent, -1);
  EXPECT_TRUE(hips.has_position);
  EXPECT_EQ(hips.order, EulerOrder::kZXY);
  EXPECT_LT((hips.offset_mm - Eigen::Vector3d(10, 20, 30)).norm(), 1e-12);
  EXPECT_TRUE(hips.end_site_mm.isZero());
  EXPECT_EQ(leg.name, "Left Up Leg");
  EXPECT_EQ(leg.parent, 0);
  EXPECT_FALSE(leg.has_position);
  EXPECT_EQ(leg.order, EulerOrder::kXYZ);
  EXPECT_LT((leg.offset_mm - Eigen::Vector3d(0, 100, 0)).norm(), 1e-12);
  EXPECT_LT((leg.end_site_mm - Eigen::Vector3d(0, 50, 0)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(read->motion.frame_time_s, 0.5);
  ASSERT_EQ(read->motion.frames.size(), 2u);

  // Frame 1: rest pose, the root at the channel position (0, 0, 0), not at its OFFSET.
  const Positions rest = ForwardKinematics(read->joints, read->motion.frames[0]);
  EXPECT_LT((rest.joint_mm.at("Left Up Leg") - Eigen::Vector3d(0, 100, 0)).norm(), 1e-12);
  EXPECT_LT((rest.end_site_mm.at("Left Up Leg") - Eigen::Vector3d(0, 150, 0)).norm(), 1e-12);
  // Frame 2, by hand: the root at (100, 200, 300) mm turned 90 deg about z; the leg offset
  // (0, 100, 0) turns to (-100, 0, 0), so the leg is at (0, 200, 300); the leg turns 90 deg
  // about x, taking its end site (0, 50, 0) to (0, 0, 50), which the root's turn about z
  // leaves alone: the end site is at (0, 200, 350).
  const Positions moved = ForwardKinematics(read->joints, read->motion.frames[1]);
  EXPECT_LT((moved.joint_mm.at("Hips") - Eigen::Vector3d(100, 200, 300)).norm(), 1e-9);
  EXPECT_LT((moved.joint_mm.at("Left Up Leg") - Eigen::Vector3d(0, 200, 300)).norm(), 1e-9);
  EXPECT_LT((moved.end_site_mm.at("Left Up Leg") - Eigen::Vector3d(0, 200, 350)).norm(), 1e-9);
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

struct BadFile {
  const char* name;
  std::string text;
  const char* line;  // ":N:" expected in the message.
  const char* what;
};

TEST(BvhRead, ErrorsNameTheFileAndLine) {
  TempDir dir;
  const std::string good = kMinimalBvh;
  const std::vector<BadFile> cases = {
      {"missing_value", Replace(good, "10 20 30 90 0 0 90 0 0", "10 20 30 90 0 0 90 0"),
       ":20:", "frame 2 has 8 values, the hierarchy has 9 channels"},
      {"extra_value", Replace(good, "0 0 0 0 0 0 0 0 0", "0 0 0 0 0 0 0 0 0 0"),
       ":19:", "frame 1 has 10 values"},
      {"bad_number", Replace(good, "10 20 30 90", "10 2O 30 90"), ":20:", "'2O' is not a number"},
      {"bad_offset", Replace(good, "OFFSET 0 10 0", "OFFSET 0 ten 0"),
       ":8:", "'ten' is not a number"},
      {"no_motion", good.substr(0, good.find("MOTION")), ":15:", "missing MOTION"},
      {"few_frames", Replace(good, "Frames:\t2", "Frames:\t3"),
       ":21:", "'Frames: 3' (line 17) but 2 frame lines"},
      {"unknown_channel",
       Replace(good, "Xrotation Yrotation Zrotation", "Xrotation Yrotation Wrot"),
       ":9:", "unknown channel 'Wrot'"},
      {"two_rotations",
       Replace(good, "CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 2 Xrotation Yrotation"),
       ":9:", "0 or 3 rotation"},
      {"channel_count", Replace(good, "CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"),
       ":9:", "fewer than 4 channels"},
      {"missing_brace", Replace(good, "\t}\r\n}\r\n", "\t}\r\n"),
       ":15:", "joint 'Hips': missing '}'"},
      {"not_bvh", "hello\n", ":1:", "must start with HIERARCHY"},
      {"frame_time", Replace(good, "Frame Time: 0.5", "Frame Time: -1"),
       ":18:", "must be positive"},
  };
  for (const BadFile& c : cases) {
    const std::string path = dir.Write(std::string(c.name) + ".bvh", c.text);
    const StatusOr<BvhFile> read = ReadBvh(path);
    ASSERT_FALSE(read.ok()) << c.name;
    EXPECT_THAT(read.message(), HasSubstr(path + c.line)) << c.name;
    EXPECT_THAT(read.message(), HasSubstr(c.what)) << c.name;
  }
  const StatusOr<BvhFile> missing = ReadBvh(dir.File("absent.bvh"));
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("absent.bvh"));
}

TEST(BvhWrite, RejectsBadInputWithoutLeavingAFile) {
  TempDir dir;
  std::vector<BvhJoint> joints(2);
  joints[0] = {"hips", -1, {0, 0, 0}, EulerOrder::kZXY, true, {0, 0, 0}};
  joints[1] = {"leg", 0, {0, 0, -400}, EulerOrder::kZXY, false, {0, 0, -400}};
  BvhMotion motion;
  motion.frames.push_back(
      {{{0, 0, 0}, {0, 0, 0}}, {Eigen::Quaterniond::Identity(), Eigen::Quaterniond::Identity()}});
  const std::string path = dir.File("bad.bvh");
  auto expect_error = [&](const std::vector<BvhJoint>& j, const BvhMotion& m, const BvhOptions& o,
                          const std::string& what) {
    const Status s = WriteBvh(path, j, m, o);
    ASSERT_FALSE(s.ok()) << what;
    EXPECT_THAT(s.message(), HasSubstr(what));
    EXPECT_FALSE(std::filesystem::exists(path)) << what;
    EXPECT_FALSE(std::filesystem::exists(path + ".tmp")) << what;
  };
  expect_error(joints, motion, {"inch", true}, "units");
  std::vector<BvhJoint> twice = joints;
  twice[1].name = "hips";
  expect_error(twice, motion, {}, "appears twice");
  std::vector<BvhJoint> spaced = joints;
  spaced[1].name = "left leg";
  expect_error(spaced, motion, {}, "white space");
  std::vector<BvhJoint> late = joints;
  late[0].parent = 1;
  expect_error(late, motion, {}, "parent 1");
  BvhMotion short_frame = motion;
  short_frame.frames[0].parent_from_joint.pop_back();
  expect_error(joints, short_frame, {}, "frame 0");
  BvhMotion nan_frame = motion;
  nan_frame.frames[0].translation_mm[0].x() = std::nan("");
  expect_error(joints, nan_frame, {}, "not finite");
  BvhMotion zero_time = motion;
  zero_time.frame_time_s = 0.0;
  expect_error(joints, zero_time, {}, "frame_time_s");
  EXPECT_TRUE(WriteBvh(path, joints, motion).ok());
}

}  // namespace
}  // namespace mocap
