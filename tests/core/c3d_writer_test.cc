// SPDX-License-Identifier: Apache-2.0
// Tests of the C3D writer: the file is parsed here independently (header words, parameter
// records by their offsets, 3D data) and compared with the take that was written.
#include "core/c3d_writer.h"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace mocap {
namespace {

using ::testing::HasSubstr;

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("mocap_c3d_writer_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// --- A minimal Intel-only C3D reader, written from the format guide for these tests. ---

uint8_t U8(const std::string& b, size_t pos) { return static_cast<uint8_t>(b.at(pos)); }
int8_t I8(const std::string& b, size_t pos) { return static_cast<int8_t>(U8(b, pos)); }
uint16_t U16(const std::string& b, size_t pos) {
  return static_cast<uint16_t>(U8(b, pos) | (U8(b, pos + 1) << 8));
}
int16_t I16(const std::string& b, size_t pos) { return static_cast<int16_t>(U16(b, pos)); }
float F32(const std::string& b, size_t pos) {
  const uint32_t bits =
      static_cast<uint32_t>(U16(b, pos)) | (static_cast<uint32_t>(U16(b, pos + 2)) << 16);
  return std::bit_cast<float>(bits);
}
// Header word n, numbered from 1 as in the guide.
uint16_t Word(const std::string& b, int n) { return U16(b, 2 * static_cast<size_t>(n - 1)); }

struct Parameter {
  int8_t type = 0;
  std::vector<int> dims;
  std::string data;
  std::string description;

  size_t count() const {
    size_t n = 1;
    for (int d : dims) n *= static_cast<size_t>(d);
    return n;
  }
  int16_t Int16(size_t i = 0) const { return I16(data, 2 * i); }
  uint16_t UInt16(size_t i = 0) const { return U16(data, 2 * i); }
  float Float(size_t i = 0) const { return F32(data, 4 * i); }
  std::string String() const { return data; }
  // Column `i` of a 2D char array, trailing spaces removed.
  std::string Row(size_t i) const {
    std::string s = data.substr(i * static_cast<size_t>(dims.at(0)), dims.at(0));
    while (!s.empty() && s.back() == ' ') s.pop_back();
    return s;
  }
};

struct ParsedC3d {
  std::string bytes;
  int parameter_block = 0;
  int parameter_blocks = 0;
  int processor = 0;
  std::map<int, std::string> groups;        // id -> name.
  std::map<std::string, Parameter> params;  // "GROUP:NAME".
  std::vector<std::string> order;           // Records in file order, for diagnostics.
  std::string error;                        // Set when the structure is broken.

  const Parameter& Get(const std::string& key) const {
    static const Parameter kMissing;
    const auto it = params.find(key);
    EXPECT_NE(it, params.end()) << "missing parameter " << key;
    return it == params.end() ? kMissing : it->second;
  }
};

// Walks the parameter section record by record following the offsets and checks that every
// record's offset matches its own contents (for parameters) and stays in the section.
ParsedC3d ParseC3d(const std::string& path) {
  ParsedC3d c3d;
  c3d.bytes = ReadBytes(path);
  const std::string& b = c3d.bytes;
  if (b.size() < 1024) {
    c3d.error = "file too short";
    return c3d;
  }
  c3d.parameter_block = U8(b, 0);
  const size_t start = static_cast<size_t>(c3d.parameter_block - 1) * 512;
  c3d.parameter_blocks = U8(b, start + 2);
  c3d.processor = U8(b, start + 3);
  const size_t end = start + 512 * static_cast<size_t>(c3d.parameter_blocks);
  if (end > b.size()) {
    c3d.error = "parameter section beyond the end of the file";
    return c3d;
  }
  std::map<int, std::vector<std::pair<std::string, Parameter>>> pending;  // By group id.
  size_t pos = start + 4;
  while (pos + 2 <= end) {
    const int name_length = std::abs(I8(b, pos));
    const int id = I8(b, pos + 1);
    if (name_length == 0) break;
    const std::string name = b.substr(pos + 2, name_length);
    const size_t offset_pos = pos + 2 + name_length;
    const int offset = I16(b, offset_pos);
    size_t content = offset_pos + 2;
    if (id < 0) {
      const int description_length = U8(b, content);
      const size_t expected = 2 + 1 + static_cast<size_t>(description_length);
      if (offset != 0 && static_cast<size_t>(offset) != expected) {
        c3d.error = "group " + name + ": offset " + std::to_string(offset) + " != size " +
                    std::to_string(expected);
        return c3d;
      }
      c3d.groups[-id] = name;
      c3d.order.push_back(name);
    } else if (id > 0) {
      Parameter p;
      p.type = I8(b, content);
      const int num_dims = U8(b, content + 1);
      for (int d = 0; d < num_dims; ++d) p.dims.push_back(U8(b, content + 2 + d));
      const size_t data_pos = content + 2 + num_dims;
      const size_t data_size = p.count() * static_cast<size_t>(std::abs(p.type));
      p.data = b.substr(data_pos, data_size);
      const int description_length = U8(b, data_pos + data_size);
      p.description = b.substr(data_pos + data_size + 1, description_length);
      const size_t expected = 2 + 2 + num_dims + data_size + 1 + description_length;
      if (offset != 0 && static_cast<size_t>(offset) != expected) {
        c3d.error = "parameter " + name + ": offset " + std::to_string(offset) + " != size " +
                    std::to_string(expected);
        return c3d;
      }
      pending[id].emplace_back(name, p);
      c3d.order.push_back(name);
    } else {
      c3d.error = "record with group id 0";
      return c3d;
    }
    if (offset == 0) break;  // Last record.
    if (offset < 0 || offset_pos + offset > end) {
      c3d.error = "offset chain leaves the parameter section at " + name;
      return c3d;
    }
    pos = offset_pos + offset;
  }
  for (const auto& [id, list] : pending) {
    const auto group = c3d.groups.find(id);
    if (group == c3d.groups.end()) {
      c3d.error = "parameter of undeclared group " + std::to_string(id);
      return c3d;
    }
    for (const auto& [name, p] : list) c3d.params[group->second + ":" + name] = p;
  }
  return c3d;
}

// --- Takes for the tests. ---

// prefix + number (appended: GCC 12 warns falsely on "literal" + std::string at -O3).
std::string Numbered(const char* prefix, int i) {
  std::string s(prefix);
  s.append(std::to_string(i));
  return s;
}

MarkerTake RandomTake(int points, int64_t frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-3000.0f, 3000.0f), unit(0.0f, 1.0f);
  MarkerTake take;
  take.rate_hz = 120.0;
  take.first_frame = 1;
  for (int i = 0; i < points; ++i) {
    take.labels.push_back(Numbered(i == 2 ? "LONG_LABEL_" : "M", i));
    take.descriptions.push_back(i % 2 ? "" : Numbered("marker number ", i));
  }
  take.Resize(frames);
  for (auto& s : take.samples) {
    if (unit(rng) < 0.2f) continue;  // Gap.
    s.position_mm = Eigen::Vector3f(coordinate(rng), coordinate(rng), coordinate(rng) + 3000.0f);
    s.residual_mm = 3.0f * unit(rng);  // Up to 3 mm: beyond the 2.55 mm the byte holds.
    s.camera_mask = static_cast<uint64_t>(rng()) & 0x3FF;  // Ten cameras, some masks 0.
  }
  take.at(0, 0).camera_mask = 0x7;   // At least one measured sample of known form...
  take.at(0, 0).residual_mm = 0.0f;  // ...with a zero residual (written as the minimum count).
  take.at(0, 0).position_mm = Eigen::Vector3f(1, 2, 3);
  return take;
}

int ExpectedCount(float residual_mm, float scale) {
  const long counts = std::lround(static_cast<double>(residual_mm) / scale);
  return static_cast<int>(std::clamp(counts, 1L, 255L));
}

TEST(C3dWriter, IndependentParseRecoversHeaderParametersAndSamples) {
  TempDir dir;
  const MarkerTake take = RandomTake(7, 53, 21);
  C3dWriteOptions options;
  options.software_version = "0.1.0";
  const std::string path = dir.File("markers.c3d");
  const Status status = WriteC3d(path, take, options);
  ASSERT_TRUE(status.ok()) << status.message();
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));

  const ParsedC3d c3d = ParseC3d(path);
  ASSERT_TRUE(c3d.error.empty()) << c3d.error;
  const std::string& b = c3d.bytes;
  // Header block.
  EXPECT_EQ(c3d.parameter_block, 2);
  EXPECT_EQ(U8(b, 1), 0x50);
  EXPECT_EQ(Word(b, 2), 7);         // Points.
  EXPECT_EQ(Word(b, 3), 0);         // Analog measurements per frame.
  EXPECT_EQ(Word(b, 4), 1);         // First frame.
  EXPECT_EQ(Word(b, 5), 53);        // Last frame.
  EXPECT_EQ(Word(b, 10), 0);        // Analog samples per frame.
  EXPECT_EQ(F32(b, 12), -0.01f);    // Scale: negative = float data.
  EXPECT_EQ(F32(b, 20), 120.0f);    // Rate.
  EXPECT_EQ(Word(b, 148), 0);       // No label/range section.
  EXPECT_EQ(Word(b, 150), 0x3039);  // Four-character event labels.
  EXPECT_EQ(Word(b, 151), 0);       // No events.
  // Parameter section header.
  EXPECT_EQ(U8(b, 512 + 1), 0x50);
  EXPECT_EQ(c3d.processor, 84);
  EXPECT_GE(c3d.parameter_blocks, 1);
  // Header and parameters agree.
  EXPECT_EQ(c3d.Get("POINT:USED").Int16(), Word(b, 2));
  EXPECT_EQ(c3d.Get("POINT:SCALE").Float(), F32(b, 12));
  EXPECT_EQ(c3d.Get("POINT:RATE").Float(), F32(b, 20));
  EXPECT_EQ(c3d.Get("POINT:DATA_START").UInt16(), Word(b, 9));
  EXPECT_EQ(Word(b, 9), 2 + c3d.parameter_blocks);
  EXPECT_EQ(c3d.Get("POINT:FRAMES").UInt16(), 53);
  EXPECT_EQ(c3d.Get("POINT:LONG_FRAMES").Float(), 53.0f);
  EXPECT_EQ(c3d.Get("POINT:UNITS").String(), "mm");
  EXPECT_EQ(c3d.Get("ANALOG:USED").Int16(), 0);
  EXPECT_EQ(c3d.Get("ANALOG:RATE").Float(), 0.0f);
  EXPECT_EQ(c3d.Get("TRIAL:ACTUAL_START_FIELD").UInt16(0), 1);
  EXPECT_EQ(c3d.Get("TRIAL:ACTUAL_START_FIELD").UInt16(1), 0);
  EXPECT_EQ(c3d.Get("TRIAL:ACTUAL_END_FIELD").UInt16(0), 53);
  EXPECT_EQ(c3d.Get("TRIAL:ACTUAL_END_FIELD").UInt16(1), 0);
  EXPECT_EQ(c3d.Get("MANUFACTURER:SOFTWARE").String(), "mocap");
  EXPECT_EQ(c3d.Get("MANUFACTURER:VERSION_LABEL").String(), "0.1.0");
  // Types as the guide defines them.
  EXPECT_EQ(c3d.Get("POINT:USED").type, 2);
  EXPECT_EQ(c3d.Get("POINT:RATE").type, 4);
  EXPECT_EQ(c3d.Get("POINT:SCALE").type, 4);
  EXPECT_EQ(c3d.Get("POINT:LABELS").type, -1);
  // Labels: fixed width = the longest label ("LONG_LABEL_2", 12 chars), one column per point.
  const Parameter& labels = c3d.Get("POINT:LABELS");
  ASSERT_EQ(labels.dims.size(), 2u);
  EXPECT_EQ(labels.dims[0], 12);
  ASSERT_EQ(labels.dims[1], 7);
  const Parameter& descriptions = c3d.Get("POINT:DESCRIPTIONS");
  ASSERT_EQ(descriptions.dims.size(), 2u);
  ASSERT_EQ(descriptions.dims[1], 7);
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(labels.Row(i), take.labels[i]);
    EXPECT_EQ(descriptions.Row(i), take.descriptions[i]);
  }

  // 3D data: four floats per point and frame from DATA_START.
  const size_t data = (static_cast<size_t>(Word(b, 9)) - 1) * 512;
  const size_t data_bytes = 53 * 7 * 16;
  EXPECT_EQ(b.size(), (data + data_bytes + 511) / 512 * 512);
  int valid = 0, invalid = 0, computed = 0, clamped = 0;
  for (int64_t f = 0; f < 53; ++f) {
    for (int p = 0; p < 7; ++p) {
      const size_t at = data + (static_cast<size_t>(f) * 7 + p) * 16;
      const MarkerTake::Sample& s = take.at(f, p);
      const float word = F32(b, at + 12);
      if (!s.valid()) {
        ++invalid;
        EXPECT_EQ(word, -1.0f);
        EXPECT_EQ(F32(b, at), 0.0f);
        EXPECT_EQ(F32(b, at + 4), 0.0f);
        EXPECT_EQ(F32(b, at + 8), 0.0f);
        continue;
      }
      ++valid;
      EXPECT_EQ(F32(b, at), s.position_mm.x());
      EXPECT_EQ(F32(b, at + 4), s.position_mm.y());
      EXPECT_EQ(F32(b, at + 8), s.position_mm.z());
      ASSERT_EQ(word, std::floor(word)) << "the residual word holds an integer";
      const int w = static_cast<int>(word);
      ASSERT_GE(w, 0);
      const int mask = (w >> 8) & 0x7F, count = w & 0xFF;
      EXPECT_EQ(mask, static_cast<int>(s.camera_mask & 0x7F));
      if ((s.camera_mask & 0x7F) == 0) {
        ++computed;
        EXPECT_EQ(w, 0) << "not measured by cameras 0-6: the whole word is 0";
        continue;
      }
      EXPECT_EQ(count, ExpectedCount(s.residual_mm, 0.01f)) << s.residual_mm;
      // The residual read back is within half a count, except where it was clamped.
      if (s.residual_mm <= 2.55f && s.residual_mm >= 0.01f) {
        EXPECT_NEAR(count * 0.01f, s.residual_mm, 0.005f + 1e-6f);
      } else {
        ++clamped;
      }
    }
  }
  EXPECT_GT(valid, 100);
  EXPECT_GT(invalid, 20);
  EXPECT_GT(computed, 0);
  EXPECT_GT(clamped, 0);
}

TEST(C3dWriter, FrameCountsBeyond16BitsGoToTrialAndLongFrames) {
  TempDir dir;
  MarkerTake take;
  take.rate_hz = 240.0;
  take.first_frame = 5;
  take.labels = {"A"};
  take.Resize(70000);
  for (int64_t f = 0; f < take.num_frames; ++f) {
    auto& s = take.at(f, 0);
    s.position_mm = Eigen::Vector3f(static_cast<float>(f), 0.0f, 1.0f);
    s.residual_mm = 0.5f;
    s.camera_mask = 1;
  }
  const std::string path = dir.File("long.c3d");
  ASSERT_TRUE(WriteC3d(path, take, {}).ok());
  const ParsedC3d c3d = ParseC3d(path);
  ASSERT_TRUE(c3d.error.empty()) << c3d.error;
  const int64_t last = 5 + 70000 - 1;
  EXPECT_EQ(Word(c3d.bytes, 4), 5);
  EXPECT_EQ(Word(c3d.bytes, 5), 65535);  // Clamped; the TRIAL words hold the truth.
  const Parameter& start = c3d.Get("TRIAL:ACTUAL_START_FIELD");
  const Parameter& end = c3d.Get("TRIAL:ACTUAL_END_FIELD");
  EXPECT_EQ(start.UInt16(0) + 65536 * start.UInt16(1), 5);
  EXPECT_EQ(end.UInt16(0) + 65536 * end.UInt16(1), last);
  EXPECT_EQ(c3d.Get("POINT:FRAMES").UInt16(), 65535);
  EXPECT_EQ(c3d.Get("POINT:LONG_FRAMES").Float(), 70000.0f);
  const size_t data = (static_cast<size_t>(Word(c3d.bytes, 9)) - 1) * 512;
  EXPECT_EQ(c3d.bytes.size(), (data + 70000 * 16 + 511) / 512 * 512);
  EXPECT_EQ(F32(c3d.bytes, data + 69999 * 16), 69999.0f);
  EXPECT_EQ(F32(c3d.bytes, data + 69999 * 16 + 12), static_cast<float>(1 << 8 | 50));
}

TEST(C3dWriter, EmptyTakeIsAValidFile) {
  TempDir dir;
  MarkerTake take;
  take.rate_hz = 100.0;
  take.labels = {"A", "B"};
  take.Resize(0);
  const std::string path = dir.File("empty.c3d");
  ASSERT_TRUE(WriteC3d(path, take, {}).ok());
  const ParsedC3d c3d = ParseC3d(path);
  ASSERT_TRUE(c3d.error.empty()) << c3d.error;
  EXPECT_EQ(c3d.Get("POINT:FRAMES").UInt16(), 0);
  EXPECT_EQ(c3d.bytes.size(), (static_cast<size_t>(Word(c3d.bytes, 9)) - 1) * 512);
}

TEST(C3dWriter, BadInputIsAnErrorAndWritesNothing) {
  TempDir dir;
  const std::string path = dir.File("bad.c3d");
  struct Case {
    const char* name;
    MarkerTake take;
    C3dWriteOptions options;
    const char* message_part;
  };
  std::vector<Case> cases;
  auto add = [&](const char* name, auto edit_take, auto edit_options, const char* part) {
    Case c{name, RandomTake(3, 4, 22), {}, part};
    edit_take(c.take);
    edit_options(c.options);
    cases.push_back(std::move(c));
  };
  auto keep_take = [](MarkerTake&) {};
  auto keep_options = [](C3dWriteOptions&) {};
  add(
      "empty labels with samples",
      [](MarkerTake& t) {
        t.labels.clear();
        t.descriptions.clear();
      },
      keep_options, "samples");
  add(
      "sample count mismatch", [](MarkerTake& t) { t.samples.pop_back(); }, keep_options,
      "samples");
  add(
      "frame count mismatch", [](MarkerTake& t) { t.num_frames = 5; }, keep_options, "samples");
  add(
      "nan rate", [](MarkerTake& t) { t.rate_hz = std::nan(""); }, keep_options, "rate_hz");
  add(
      "infinite rate", [](MarkerTake& t) { t.rate_hz = INFINITY; }, keep_options, "rate_hz");
  add(
      "zero rate", [](MarkerTake& t) { t.rate_hz = 0; }, keep_options, "rate_hz");
  add(
      "first frame 0", [](MarkerTake& t) { t.first_frame = 0; }, keep_options, "first_frame");
  add(
      "descriptions count", [](MarkerTake& t) { t.descriptions.pop_back(); }, keep_options,
      "descriptions");
  add(
      "nan position",
      [](MarkerTake& t) {
        t.at(1, 1) = {Eigen::Vector3f(NAN, 0, 0), 1.0f, 1};
      },
      keep_options, "not finite");
  add(
      "empty label", [](MarkerTake& t) { t.labels[1] = ""; }, keep_options, "label");
  add(
      "label too long", [](MarkerTake& t) { t.labels[1] = std::string(33, 'X'); }, keep_options,
      "32");
  add(
      "duplicate label", [](MarkerTake& t) { t.labels[2] = t.labels[0]; }, keep_options, "twice");
  add(
      "control character", [](MarkerTake& t) { t.labels[0] = "A\tB"; }, keep_options,
      "non-printable");
  add(
      "too many points",
      [](MarkerTake& t) {
        t.labels.clear();
        t.descriptions.clear();
        for (int i = 0; i < 256; ++i) t.labels.push_back(Numbered("P", i));
        t.Resize(1);
      },
      keep_options, "255");
  add(
      "units", keep_take, [](C3dWriteOptions& o) { o.units = "m"; }, "units");
  add(
      "residual scale", keep_take, [](C3dWriteOptions& o) { o.residual_scale = 0; },
      "residual_scale");
  add(
      "residual scale nan", keep_take, [](C3dWriteOptions& o) { o.residual_scale = NAN; },
      "residual_scale");
  for (const Case& c : cases) {
    const Status status = WriteC3d(path, c.take, c.options);
    ASSERT_FALSE(status.ok()) << c.name;
    EXPECT_THAT(status.message(), HasSubstr(c.message_part)) << c.name;
    EXPECT_THAT(status.message(), HasSubstr(path)) << c.name;
    EXPECT_FALSE(std::filesystem::exists(path)) << c.name;
    EXPECT_FALSE(std::filesystem::exists(path + ".tmp")) << c.name;
  }
  // 255 points are fine.
  MarkerTake many;
  many.rate_hz = 60.0;
  for (int i = 0; i < 255; ++i) many.labels.push_back(Numbered("P", i));
  many.Resize(2);
  EXPECT_TRUE(WriteC3d(path, many, {}).ok());
}

TEST(C3dWriter, UnwritablePathIsAnErrorNamingThePath) {
  const std::string path = "/nonexistent/folder/markers.c3d";
  const Status status = WriteC3d(path, RandomTake(2, 3, 23), {});
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr(path));
}

TEST(C3dWriter, ReplacesAnExistingFileWhole) {
  TempDir dir;
  const std::string path = dir.File("markers.c3d");
  ASSERT_TRUE(WriteC3d(path, RandomTake(9, 200, 24), {}).ok());
  ASSERT_TRUE(WriteC3d(path, RandomTake(2, 3, 25), {}).ok());
  const ParsedC3d c3d = ParseC3d(path);
  ASSERT_TRUE(c3d.error.empty()) << c3d.error;
  EXPECT_EQ(Word(c3d.bytes, 2), 2);
  const size_t data = (static_cast<size_t>(Word(c3d.bytes, 9)) - 1) * 512;
  EXPECT_EQ(c3d.bytes.size(), (data + 2 * 3 * 16 + 511) / 512 * 512);
}

// The same parser on files from other systems: it validates the parser itself, and our
// layout conventions are checked against theirs.
TEST(C3dWriter, LayoutMatchesSampleFilesFromOtherSystems) {
  const std::filesystem::path samples = std::filesystem::path(MOCAP_SHARED_DATA_DIR) / "c3d";
  const std::filesystem::path walk = samples / "walk1_motion_analysis.c3d";
  const std::filesystem::path eb015 = samples / "sample_01" / "Eb015pr.c3d";
  if (!std::filesystem::exists(walk) || !std::filesystem::exists(eb015)) {
    GTEST_SKIP() << "C3D sample files not found under " << samples;
  }
  TempDir dir;
  const std::string ours_path = dir.File("ours.c3d");
  ASSERT_TRUE(WriteC3d(ours_path, RandomTake(5, 10, 26), {}).ok());
  const ParsedC3d ours = ParseC3d(ours_path);
  ASSERT_TRUE(ours.error.empty()) << ours.error;

  const ParsedC3d vendor = ParseC3d(walk.string());
  ASSERT_TRUE(vendor.error.empty()) << vendor.error;
  // What the sample README says about it: 49 points, 151 frames, 60 Hz, float storage.
  EXPECT_EQ(Word(vendor.bytes, 2), 49);
  EXPECT_EQ(vendor.Get("POINT:USED").Int16(), 49);
  EXPECT_EQ(vendor.Get("POINT:FRAMES").Int16(), 151);
  EXPECT_EQ(vendor.Get("POINT:RATE").Float(), 60.0f);
  EXPECT_LT(vendor.Get("POINT:SCALE").Float(), 0.0f);
  EXPECT_EQ(vendor.Get("POINT:LABELS").dims.at(1), 49);

  const ParsedC3d reference = ParseC3d(eb015.string());
  ASSERT_TRUE(reference.error.empty()) << reference.error;
  EXPECT_EQ(reference.Get("POINT:USED").Int16(), 26);
  EXPECT_EQ(reference.Get("POINT:FRAMES").Int16(), 450);
  EXPECT_EQ(reference.Get("POINT:RATE").Float(), 50.0f);
  EXPECT_EQ(Word(reference.bytes, 150), 0x3039);  // Like ours.
  for (const ParsedC3d* other : {&vendor, &reference}) {
    EXPECT_EQ(other->processor, ours.processor);
    EXPECT_EQ(U8(other->bytes, 1), U8(ours.bytes, 1));
    EXPECT_EQ(other->Get("POINT:DATA_START").UInt16(), Word(other->bytes, 9));
    for (const char* key :
         {"POINT:USED", "POINT:FRAMES", "POINT:DATA_START", "POINT:SCALE", "POINT:RATE",
          "POINT:LABELS", "POINT:UNITS", "POINT:DESCRIPTIONS", "ANALOG:USED", "ANALOG:RATE"}) {
      const Parameter& theirs = other->Get(key);
      const Parameter& mine = ours.Get(key);
      EXPECT_EQ(theirs.type, mine.type) << key;
      EXPECT_EQ(theirs.dims.size(), mine.dims.size()) << key;
    }
  }
  // Intel float samples of the reference capture decode to finite, plausible coordinates.
  const size_t data = (static_cast<size_t>(Word(reference.bytes, 9)) - 1) * 512;
  const float x = F32(reference.bytes, data);
  EXPECT_TRUE(std::isfinite(x));
  EXPECT_LT(std::abs(x), 1e5f);
}

}  // namespace
}  // namespace mocap
