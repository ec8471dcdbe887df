// SPDX-License-Identifier: Apache-2.0
// Round trips through our C3D writer and reader (random takes, gaps, residuals and camera masks,
// more than 255 points through LABELS2 ..., long takes), with the parameter section checked by
// the independent test parser (tests/common/c3d_test_reader.h).
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/c3d_test_reader.h"
#include "common/temp_dir.h"
#include "core/c3d_reader.h"
#include "core/c3d_writer.h"

namespace mocap {
namespace {

using ::testing::HasSubstr;

using ::mocap::test::TempDir;

std::string Numbered(const char* prefix, int i) {
  std::string s(prefix);
  s.append(std::to_string(i));
  return s;
}

// Random positions, ~20% gaps, residuals over the whole byte range and beyond, masks over ten
// cameras (some 0: computed samples).
MarkerTake RandomTake(int points, int64_t frames, uint32_t seed, int64_t first_frame = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-5000.0f, 5000.0f), unit(0.0f, 1.0f);
  MarkerTake take;
  take.rate_hz = 50.0 + (seed % 7) * 30.0;
  take.first_frame = first_frame;
  for (int i = 0; i < points; ++i) {
    take.labels.push_back(Numbered(i % 3 == 0 ? "Marker" : "M", i));
    take.descriptions.push_back(i % 4 == 1 ? "" : Numbered("description of ", i));
  }
  take.Resize(frames);
  for (auto& s : take.samples) {
    if (unit(rng) < 0.2f) continue;
    s.position_mm = Eigen::Vector3f(coordinate(rng), coordinate(rng), coordinate(rng));
    s.residual_mm = 3.0f * unit(rng);
    s.camera_mask = static_cast<uint64_t>(rng()) & 0x3FF;
  }
  return take;
}

// What a sample reads back as, from the format's rules (C3D user guide, "3D point data"): the
// residual byte is round(residual / scale) clamped to 1..255 for measured samples, the mask
// keeps cameras 0..6, and a sample no camera 0..6 measured is stored as "computed" (word 0).
MarkerTake::Sample Expected(const MarkerTake::Sample& s, float residual_scale) {
  if (!s.valid()) return {};
  MarkerTake::Sample e = s;
  e.camera_mask = s.camera_mask & 0x7F;
  if (e.camera_mask == 0) {
    e.residual_mm = 0.0f;
  } else {
    const double counts = std::round(static_cast<double>(s.residual_mm) / residual_scale);
    e.residual_mm = static_cast<float>(std::clamp(counts, 1.0, 255.0) * residual_scale);
  }
  return e;
}

void ExpectSameTake(const C3dFile& file, const MarkerTake& take, float residual_scale) {
  const MarkerTake& read = file.points;
  EXPECT_EQ(read.rate_hz, static_cast<double>(static_cast<float>(take.rate_hz)));
  EXPECT_EQ(read.first_frame, take.first_frame);
  ASSERT_EQ(read.num_frames, take.num_frames);
  ASSERT_EQ(read.labels, take.labels);
  ASSERT_EQ(read.descriptions.size(), take.labels.size());
  for (size_t i = 0; i < take.descriptions.size(); ++i) {
    EXPECT_EQ(read.descriptions[i], take.descriptions[i].substr(0, 32)) << i;
  }
  ASSERT_EQ(read.samples.size(), take.samples.size());
  for (size_t i = 0; i < take.samples.size(); ++i) {
    const MarkerTake::Sample e = Expected(take.samples[i], residual_scale);
    const MarkerTake::Sample& r = read.samples[i];
    ASSERT_EQ(r.valid(), e.valid()) << "sample " << i;
    if (!e.valid()) continue;
    ASSERT_EQ(r.position_mm, e.position_mm) << "sample " << i;  // Floats stored bit for bit.
    ASSERT_EQ(r.camera_mask, e.camera_mask) << "sample " << i;
    ASSERT_NEAR(r.residual_mm, e.residual_mm, 1e-5f * (1.0f + e.residual_mm)) << "sample " << i;
  }
  EXPECT_TRUE(file.warnings.empty()) << file.warnings.front();
}

TEST(C3dRoundTrip, RandomTakesReadBackUnchanged) {
  TempDir dir;
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    const MarkerTake take = RandomTake(1 + static_cast<int>(seed * 5), 40 + seed * 11, seed,
                                       1 + static_cast<int64_t>(seed) * 100);
    C3dWriteOptions options;
    options.residual_scale = seed % 2 ? 0.01f : 0.05f;
    const std::string path = dir.File(Numbered("take", static_cast<int>(seed)) + ".c3d");
    ASSERT_TRUE(WriteC3d(path, take, options).ok());
    const StatusOr<C3dFile> file = ReadC3d(path);
    ASSERT_TRUE(file.ok()) << file.message();
    SCOPED_TRACE(path);
    EXPECT_EQ(file->processor, C3dProcessor::kIntel);
    EXPECT_EQ(file->units, "mm");
    EXPECT_EQ(file->header.num_points, take.num_points());
    EXPECT_LT(file->header.scale, 0.0f);
    ExpectSameTake(*file, take, options.residual_scale);
    EXPECT_TRUE(file->events.empty());
    EXPECT_TRUE(file->analog_labels.empty());
  }
}

TEST(C3dRoundTrip, CompleteParameterSectionReadsBackThroughBothReaders) {
  TempDir dir;
  const MarkerTake take = RandomTake(4, 10, 11, 3);
  C3dWriteOptions options;
  options.company = "Ballet archive";
  options.software_version = "9.8.7";
  const std::string path = dir.File("params.c3d");
  ASSERT_TRUE(WriteC3d(path, take, options).ok());

  const c3d_test::ParsedC3d parsed = c3d_test::ParseC3d(path);
  ASSERT_TRUE(parsed.error.empty()) << parsed.error;
  // ANALOG with zero channels, as the guide lays out an analog group without data.
  EXPECT_EQ(parsed.Get("ANALOG:USED").Int16(), 0);
  EXPECT_EQ(parsed.Get("ANALOG:GEN_SCALE").Float(), 1.0f);
  EXPECT_EQ(parsed.Get("ANALOG:BITS").Int16(), 16);
  EXPECT_EQ(parsed.Get("ANALOG:FORMAT").String(), "SIGNED");
  for (const char* key : {"ANALOG:LABELS", "ANALOG:DESCRIPTIONS", "ANALOG:UNITS"}) {
    const c3d_test::Parameter& p = parsed.Get(key);
    EXPECT_EQ(p.type, -1) << key;
    ASSERT_EQ(p.dims.size(), 2u) << key;
    EXPECT_EQ(p.dims[1], 0) << key;
  }
  for (const char* key : {"ANALOG:SCALE", "ANALOG:OFFSET"}) {
    const c3d_test::Parameter& p = parsed.Get(key);
    ASSERT_EQ(p.dims.size(), 1u) << key;
    EXPECT_EQ(p.dims[0], 0) << key;
    EXPECT_TRUE(p.data.empty()) << key;
  }
  EXPECT_EQ(parsed.Get("TRIAL:CAMERA_RATE").Float(), static_cast<float>(take.rate_hz));
  EXPECT_EQ(parsed.Get("MANUFACTURER:COMPANY").String(), "Ballet archive");
  EXPECT_EQ(parsed.Get("MANUFACTURER:SOFTWARE").String(), "mocap");
  EXPECT_EQ(parsed.Get("MANUFACTURER:VERSION_LABEL").String(), "9.8.7");

  // Our reader sees the same groups and parameters.
  const StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  std::vector<std::string> groups;
  for (const C3dGroup& g : file->groups) groups.push_back(g.name);
  EXPECT_THAT(groups, ::testing::UnorderedElementsAre("POINT", "ANALOG", "TRIAL", "MANUFACTURER"));
  EXPECT_EQ(file->parameters.size(), parsed.params.size());
  for (const C3dParameter& p : file->parameters) {
    const std::string key = p.group + ":" + p.name;
    ASSERT_TRUE(parsed.Has(key)) << key;
    const c3d_test::Parameter& q = parsed.Get(key);
    EXPECT_EQ(p.type, q.type) << key;
    EXPECT_EQ(p.dimensions, q.dims) << key;
    EXPECT_EQ(p.description, q.description) << key;
  }
  const C3dParameter* company = file->Find("manufacturer", "company");
  ASSERT_NE(company, nullptr);
  ASSERT_EQ(company->strings.size(), 1u);
  EXPECT_EQ(company->strings[0], "Ballet archive");
  EXPECT_EQ(file->analog_rate_hz, 0.0);
  ExpectSameTake(*file, take, options.residual_scale);
}

// Six hundred points: LABELS, LABELS2 and LABELS3 of 255, 255 and 90 columns, as Vicon, ezc3d
// and btk write and read them; the independent parser sees the split, our reader joins it.
TEST(C3dRoundTrip, MoreThan255PointsGoThroughLabels2) {
  TempDir dir;
  const int kPoints = 600;
  const MarkerTake take = RandomTake(kPoints, 5, 12);
  const std::string path = dir.File("many.c3d");
  const Status status = WriteC3d(path, take, {});
  ASSERT_TRUE(status.ok()) << status.message();

  const c3d_test::ParsedC3d parsed = c3d_test::ParseC3d(path);
  ASSERT_TRUE(parsed.error.empty()) << parsed.error;
  EXPECT_EQ(c3d_test::Word(parsed.bytes, 2), kPoints);
  EXPECT_EQ(parsed.Get("POINT:USED").UInt16(), kPoints);
  std::vector<std::string> labels, descriptions;
  const int expected_columns[] = {255, 255, 90};
  for (int k = 0; k < 3; ++k) {
    const std::string suffix = k == 0 ? "" : std::to_string(k + 1);
    for (const auto& [base, out] :
         {std::pair{"POINT:LABELS", &labels}, std::pair{"POINT:DESCRIPTIONS", &descriptions}}) {
      const c3d_test::Parameter& p = parsed.Get(base + suffix);
      ASSERT_EQ(p.dims.size(), 2u) << base << suffix;
      ASSERT_EQ(p.dims[1], expected_columns[k]) << base << suffix;
      for (int i = 0; i < p.dims[1]; ++i) out->push_back(p.Row(static_cast<size_t>(i)));
    }
  }
  EXPECT_FALSE(parsed.Has("POINT:LABELS4"));
  EXPECT_EQ(labels, take.labels);
  EXPECT_EQ(descriptions, take.descriptions);
  // The data block holds all 600 points per frame.
  const size_t data = (static_cast<size_t>(c3d_test::Word(parsed.bytes, 9)) - 1) * 512;
  EXPECT_EQ(parsed.bytes.size(), (data + 5 * kPoints * 16 + 511) / 512 * 512);
  const MarkerTake::Sample& last = take.at(4, kPoints - 1);
  const size_t at = data + (4 * static_cast<size_t>(kPoints) + kPoints - 1) * 16;
  EXPECT_EQ(c3d_test::F32(parsed.bytes, at + 12) < 0, !last.valid());
  if (last.valid()) {
    EXPECT_EQ(c3d_test::F32(parsed.bytes, at), last.position_mm.x());
  }

  const StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  ExpectSameTake(*file, take, 0.01f);
}

// The largest takes the 255-block parameter section holds (6-character labels, no
// descriptions: 15000 points in 59 LABELS parameters), and a clear error beyond it.
TEST(C3dRoundTrip, ThousandsOfPointsAndTheParameterSectionLimit) {
  TempDir dir;
  MarkerTake take;
  take.rate_hz = 100.0;
  for (int i = 0; i < 15000; ++i) take.labels.push_back(Numbered("P", i));
  take.Resize(2);
  take.at(1, 14999) = {Eigen::Vector3f(1, 2, 3), 0.5f, 0x41};
  const std::string path = dir.File("huge.c3d");
  const Status status = WriteC3d(path, take, {});
  ASSERT_TRUE(status.ok()) << status.message();
  const c3d_test::ParsedC3d parsed = c3d_test::ParseC3d(path);
  ASSERT_TRUE(parsed.error.empty()) << parsed.error;
  EXPECT_EQ(parsed.Get("POINT:LABELS59").dims.at(1), 15000 - 58 * 255);
  EXPECT_EQ(parsed.Get("POINT:LABELS59").Row(0), "P14790");
  EXPECT_LE(parsed.parameter_blocks, 255);
  const StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  ExpectSameTake(*file, take, 0.01f);

  // 30000 labels of 6 characters need more than 255 parameter blocks.
  take.labels.clear();
  for (int i = 0; i < 30000; ++i) take.labels.push_back(Numbered("Q", 10000 + i));
  take.Resize(1);
  const std::string too_big = dir.File("too_big.c3d");
  const Status error = WriteC3d(too_big, take, {});
  ASSERT_FALSE(error.ok());
  EXPECT_THAT(error.message(), HasSubstr(too_big));
  EXPECT_THAT(error.message(), HasSubstr("255"));
  EXPECT_THAT(error.message(), HasSubstr("30000 points"));
  EXPECT_FALSE(std::filesystem::exists(too_big));
}

TEST(C3dRoundTrip, LongTakeBeyond65535FramesKeepsCountAndFirstFrame) {
  TempDir dir;
  MarkerTake take;
  take.rate_hz = 1000.0;
  take.first_frame = 70001;  // Beyond the header's 16-bit word: only TRIAL holds it.
  take.labels = {"A", "B"};
  take.Resize(66000);
  for (int64_t f = 0; f < take.num_frames; f += 3) {
    take.at(f, 0) = {Eigen::Vector3f(static_cast<float>(f), 1.0f, 2.0f), 0.2f, 0x3};
  }
  const std::string path = dir.File("long.c3d");
  ASSERT_TRUE(WriteC3d(path, take, {}).ok());
  const StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  ExpectSameTake(*file, take, 0.01f);
}

TEST(C3dRoundTrip, EmptyAndPointlessTakesReadBack) {
  TempDir dir;
  MarkerTake no_frames;
  no_frames.rate_hz = 60.0;
  no_frames.labels = {"A", "B"};
  no_frames.Resize(0);
  MarkerTake no_points;
  no_points.rate_hz = 60.0;
  no_points.Resize(25);
  for (const MarkerTake* take : {&no_frames, &no_points}) {
    const std::string path = dir.File("empty.c3d");
    ASSERT_TRUE(WriteC3d(path, *take, {}).ok());
    const StatusOr<C3dFile> file = ReadC3d(path);
    ASSERT_TRUE(file.ok()) << file.message();
    EXPECT_EQ(file->points.labels, take->labels);
    EXPECT_EQ(file->points.num_frames, take->labels.empty() ? 25 : 0);
    EXPECT_TRUE(file->points.samples.empty());
  }
}

}  // namespace
}  // namespace mocap
