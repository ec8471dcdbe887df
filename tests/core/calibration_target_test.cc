// SPDX-License-Identifier: Apache-2.0
// Tests of calibration targets as data: the shipped wands and L-frame, and bad-input errors.
#include "core/calibration_target.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/temp_dir.h"

namespace mocap {
namespace {

using ::testing::HasSubstr;

TEST(CalibrationTarget, Wand500IsALinear500MmWandWithAnOffCentreMiddle) {
  const auto wand = LoadBuiltinCalibrationTarget("wand500");
  ASSERT_TRUE(wand.ok()) << wand.message();
  EXPECT_EQ(wand->kind, TargetKind::kWand);
  ASSERT_EQ(wand->markers.size(), 3u);
  EXPECT_TRUE(wand->IsLinear());
  EXPECT_DOUBLE_EQ(wand->LengthMm(), 500.0);
  // The ends can be told apart: the middle marker is not at the centre.
  EXPECT_GT(std::abs(wand->DistanceMm(0, 1) - wand->DistanceMm(1, 2)), 50.0);
}

TEST(CalibrationTarget, TWandIsPlanarWithAnAsymmetricBar) {
  const auto wand = LoadBuiltinCalibrationTarget("twand5");
  ASSERT_TRUE(wand.ok()) << wand.message();
  ASSERT_EQ(wand->markers.size(), 5u);
  EXPECT_FALSE(wand->IsLinear());
  EXPECT_NE(wand->DistanceMm(0, 1), wand->DistanceMm(1, 2));
  for (const TargetMarker& marker : wand->markers) {
    EXPECT_EQ(marker.position_in_target_mm.z(), 0.0) << marker.name;
  }
}

TEST(CalibrationTarget, LFrameHasDistinctDistancesAndLiesFlat) {
  const auto frame = LoadBuiltinCalibrationTarget("lframe4");
  ASSERT_TRUE(frame.ok()) << frame.message();
  EXPECT_EQ(frame->kind, TargetKind::kFloorFrame);
  ASSERT_EQ(frame->markers.size(), 4u);
  // Every pairwise distance differs from every other, so the markers can be identified.
  std::vector<double> distances;
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) distances.push_back(frame->DistanceMm(i, j));
  }
  for (size_t a = 0; a < distances.size(); ++a) {
    for (size_t b = a + 1; b < distances.size(); ++b) {
      EXPECT_GT(std::abs(distances[a] - distances[b]), 20.0);
    }
  }
  const double height = frame->markers[0].position_in_target_mm.z();
  EXPECT_GT(height, 0.0);
  for (const TargetMarker& marker : frame->markers) {
    EXPECT_EQ(marker.position_in_target_mm.z(), height);
  }
}

TEST(CalibrationTarget, UnknownNameListsTheBuiltInOnes) {
  const auto target = LoadBuiltinCalibrationTarget("wand999");
  ASSERT_FALSE(target.ok());
  EXPECT_THAT(target.message(), HasSubstr("wand500"));
  EXPECT_THAT(target.message(), HasSubstr("wand999"));
}

TEST(CalibrationTarget, BadFilesGiveErrorsNamingTheMarkerAndField) {
  test::TempDir dir;
  struct Case {
    const char* text;
    const char* expected;
  };
  const Case cases[] = {
      {"name = \"w\"\nkind = \"stick\"\n", "'kind'"},
      {"name = \"w\"\nkind = \"wand\"\n", "[[marker]]"},
      {"name = \"w\"\nkind = \"wand\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, 0]\n",
       "marker 0 (a): 'position_mm'"},
      {"name = \"w\"\nkind = \"wand\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, 0, 0]\n"
       "[[marker]]\nname = \"a\"\nposition_mm = [100, 0, 0]\n",
       "marker 1 (a): 'name' is used"},
      {"name = \"w\"\nkind = \"wand\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, 0, 0]\n"
       "[[marker]]\nname = \"b\"\nposition_mm = [5, 0, 0]\n",
       "marker 1 (b): closer than one marker diameter to 'a'"},
      {"name = \"w\"\nkind = \"wand\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, 0, 0]\n"
       "[[marker]]\nname = \"b\"\nposition_mm = [100, 0, 0]\n",
       "at least 3 markers"},
      {"name = \"f\"\nkind = \"floor_frame\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, 0, 0]\n"
       "[[marker]]\nname = \"b\"\nposition_mm = [100, 0, 0]\n"
       "[[marker]]\nname = \"c\"\nposition_mm = [300, 0, 0]\n",
       "must not lie on one line"},
      {"name = \"w\"\nkind = \"wand\"\n[[marker]]\nname = \"a\"\nposition_mm = [0, \"x\", 0]\n",
       "'position_mm' element 1 must be a number, not a string"},
  };
  for (const Case& c : cases) {
    const std::string path = dir.Write("t.toml", c.text);
    const auto target = LoadCalibrationTarget(path);
    ASSERT_FALSE(target.ok()) << c.text;
    EXPECT_THAT(target.message(), HasSubstr(path)) << c.text;
    EXPECT_THAT(target.message(), HasSubstr(c.expected)) << c.text;
  }
}

}  // namespace
}  // namespace mocap
