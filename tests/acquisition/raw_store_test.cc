// SPDX-License-Identifier: Apache-2.0
// Tests of acquisition/raw_store: bit-exact round trip, the documented schema read with plain
// SQLite, concurrent reading, crash survival, refused and broken files, disk full, speed.
#include "acquisition/raw_store.h"

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <regex>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/alloc_counter.h"
#include "common/temp_dir.h"

namespace mocap::acquisition {
namespace {

using ::testing::HasSubstr;

RawStoreInfo MakeInfo(int num_cameras) {
  RawStoreInfo info;
  info.kind = "wand";
  info.rate_hz = 119.88;
  for (int i = 0; i < num_cameras; ++i) info.camera_names.push_back("cam_" + std::to_string(i));
  return info;
}

// Doubles and floats whose bits a lossy store would change (NaN payloads, signed zero,
// subnormals, the extremes).
const std::vector<double>& ExtremeDoubles() {
  static const std::vector<double> values = {
      0.0,
      -0.0,
      std::numeric_limits<double>::denorm_min(),
      -std::numeric_limits<double>::denorm_min(),
      std::numeric_limits<double>::min(),
      std::numeric_limits<double>::max(),
      std::numeric_limits<double>::lowest(),
      std::numeric_limits<double>::infinity(),
      -std::numeric_limits<double>::infinity(),
      std::numeric_limits<double>::quiet_NaN(),
      std::bit_cast<double>(uint64_t{0x7FF0'0000'0000'0001}),  // Signalling NaN with payload.
      std::bit_cast<double>(uint64_t{0xFFF8'0000'DEAD'BEEF}),  // Negative NaN with payload.
      1.0 / 3.0,
  };
  return values;
}

const std::vector<float>& ExtremeFloats() {
  static const std::vector<float> values = {
      0.0f,
      -0.0f,
      std::numeric_limits<float>::denorm_min(),
      std::numeric_limits<float>::max(),
      std::numeric_limits<float>::lowest(),
      std::numeric_limits<float>::infinity(),
      std::bit_cast<float>(uint32_t{0x7FC0'1234}),
      std::bit_cast<float>(uint32_t{0xFF80'0001}),
  };
  return values;
}

Centroid RandomCentroid(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> pixel(-10.0, 2000.0);
  std::uniform_int_distribution<int> pick(0, 9);
  Centroid c;
  c.x_px = pixel(rng);
  c.y_px = pixel(rng);
  c.area_px = static_cast<float>(pixel(rng));
  c.peak = static_cast<float>(pixel(rng));
  c.roundness = static_cast<float>(pixel(rng) / 2000.0);
  c.quality = static_cast<CentroidQuality>(std::uniform_int_distribution<int>(0, 4)(rng));
  // Every so often a value that only a bit-exact store keeps.
  if (pick(rng) == 0) {
    const auto& d = ExtremeDoubles();
    c.x_px = d[rng() % d.size()];
    c.y_px = d[rng() % d.size()];
  }
  if (pick(rng) == 0) {
    const auto& f = ExtremeFloats();
    c.area_px = f[rng() % f.size()];
    c.peak = f[rng() % f.size()];
    c.roundness = f[rng() % f.size()];
  }
  return c;
}

// Random frame sets with absent cameras (some still carrying centroids), empty lists, extreme
// integers, and indices appended out of order.
std::vector<FrameSet2D> RandomFrameSets(int count, int num_cameras, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int64_t> indices(static_cast<size_t>(count));
  std::iota(indices.begin(), indices.end(), int64_t{-5});
  indices.front() = std::numeric_limits<int64_t>::min();
  indices.back() = std::numeric_limits<int64_t>::max();
  std::shuffle(indices.begin(), indices.end(), rng);
  std::vector<FrameSet2D> sets(static_cast<size_t>(count));
  for (size_t s = 0; s < sets.size(); ++s) {
    FrameSet2D& set = sets[s];
    set.index = indices[s];
    set.rig_time_ns = static_cast<int64_t>(rng());
    set.cameras.resize(static_cast<size_t>(num_cameras));
    for (CameraCentroids& camera : set.cameras) {
      camera.present = rng() % 5 != 0;
      camera.frame_id = static_cast<int64_t>(rng());
      camera.device_timestamp_ns = static_cast<int64_t>(rng());
      const int n = static_cast<int>(rng() % 4 == 0 ? 0 : rng() % 30);
      if (camera.present || rng() % 2 == 0) {
        for (int i = 0; i < n; ++i) camera.centroids.push_back(RandomCentroid(rng));
      }
    }
  }
  // Every quality value appears, and the integer extremes.
  for (int q = 0; q <= 4; ++q) {
    Centroid c;
    c.quality = static_cast<CentroidQuality>(q);
    sets[0].cameras[0].centroids.push_back(c);
  }
  sets[1].cameras[0].frame_id = std::numeric_limits<int64_t>::min();
  sets[1].cameras[0].device_timestamp_ns = std::numeric_limits<int64_t>::max();
  sets[1].rig_time_ns = std::numeric_limits<int64_t>::min();
  return sets;
}

// Bit-for-bit comparison (NaN != NaN as numbers, so compare representations).
void ExpectSameBits(const FrameSet2D& expected, const FrameSet2D& actual) {
  ASSERT_EQ(expected.index, actual.index);
  EXPECT_EQ(expected.rig_time_ns, actual.rig_time_ns) << "frame set " << expected.index;
  ASSERT_EQ(expected.cameras.size(), actual.cameras.size());
  for (size_t i = 0; i < expected.cameras.size(); ++i) {
    const CameraCentroids& e = expected.cameras[i];
    const CameraCentroids& a = actual.cameras[i];
    EXPECT_EQ(e.present, a.present) << "frame set " << expected.index << " camera " << i;
    EXPECT_EQ(e.frame_id, a.frame_id);
    EXPECT_EQ(e.device_timestamp_ns, a.device_timestamp_ns);
    ASSERT_EQ(e.centroids.size(), a.centroids.size())
        << "frame set " << expected.index << " camera " << i;
    for (size_t k = 0; k < e.centroids.size(); ++k) {
      const Centroid& ec = e.centroids[k];
      const Centroid& ac = a.centroids[k];
      EXPECT_EQ(std::bit_cast<uint64_t>(ec.x_px), std::bit_cast<uint64_t>(ac.x_px));
      EXPECT_EQ(std::bit_cast<uint64_t>(ec.y_px), std::bit_cast<uint64_t>(ac.y_px));
      EXPECT_EQ(std::bit_cast<uint32_t>(ec.area_px), std::bit_cast<uint32_t>(ac.area_px));
      EXPECT_EQ(std::bit_cast<uint32_t>(ec.peak), std::bit_cast<uint32_t>(ac.peak));
      EXPECT_EQ(std::bit_cast<uint32_t>(ec.roundness), std::bit_cast<uint32_t>(ac.roundness));
      EXPECT_EQ(ec.quality, ac.quality);
    }
  }
}

std::vector<FrameSet2D> SortedByIndex(std::vector<FrameSet2D> sets) {
  std::sort(sets.begin(), sets.end(),
            [](const FrameSet2D& a, const FrameSet2D& b) { return a.index < b.index; });
  return sets;
}

// Simple consecutive frame sets of `num_cameras` x `num_centroids`.
FrameSet2D SimpleFrameSet(int64_t index, int num_cameras, int num_centroids) {
  FrameSet2D set;
  set.index = index;
  set.rig_time_ns = index * 8'333'333;
  set.cameras.resize(static_cast<size_t>(num_cameras));
  for (int c = 0; c < num_cameras; ++c) {
    CameraCentroids& camera = set.cameras[static_cast<size_t>(c)];
    camera.present = true;
    camera.frame_id = index;
    camera.device_timestamp_ns = set.rig_time_ns + c;
    for (int k = 0; k < num_centroids; ++k) {
      Centroid centroid;
      centroid.x_px = 100.0 + 10.0 * k + 1e-3 * static_cast<double>(index);
      centroid.y_px = 50.0 + 7.0 * c;
      centroid.area_px = 30.0f;
      centroid.peak = 250.0f;
      centroid.roundness = 0.95f;
      camera.centroids.push_back(centroid);
    }
  }
  return set;
}

std::vector<int64_t> ReadIndices(const RawStoreReader& reader) {
  std::vector<int64_t> indices;
  Status s = reader.ForEach([&](const FrameSet2D& set) {
    indices.push_back(set.index);
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.message();
  return indices;
}

std::vector<int64_t> Range(int64_t begin, int64_t end) {
  std::vector<int64_t> values;
  for (int64_t i = begin; i < end; ++i) values.push_back(i);
  return values;
}

TEST(RawStore, RoundTripIsBitExactAndInIndexOrder) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  RawStoreInfo info = MakeInfo(4);
  info.camera_names[2] = "side 'left' \"ü\"";  // Quotes and UTF-8 go through as text.
  const std::vector<FrameSet2D> sets = RandomFrameSets(500, 4, 7);
  RawStoreOptions options;
  options.frame_sets_per_transaction = 64;  // 500 = 7 full transactions and a partial one.
  {
    auto writer = RawStoreWriter::Create(path, info, options);
    ASSERT_TRUE(writer.ok()) << writer.message();
    for (const FrameSet2D& set : sets) ASSERT_TRUE((*writer)->Append(set).ok());
    EXPECT_EQ((*writer)->frame_sets_written(), 500);
    Status s = (*writer)->Close();
    ASSERT_TRUE(s.ok()) << s.message();
  }
  // A clean close leaves one self-contained file (the WAL is checkpointed and removed).
  EXPECT_FALSE(std::filesystem::exists(path + "-wal"));

  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->info().kind, "wand");
  EXPECT_EQ((*reader)->info().rate_hz, 119.88);
  EXPECT_EQ((*reader)->info().camera_names, info.camera_names);
  EXPECT_TRUE(std::regex_match((*reader)->info().created_utc,
                               std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")))
      << (*reader)->info().created_utc;
  EXPECT_EQ((*reader)->num_frame_sets(), 500);

  auto all = (*reader)->ReadAll();
  ASSERT_TRUE(all.ok()) << all.message();
  const std::vector<FrameSet2D> expected = SortedByIndex(sets);
  ASSERT_EQ(all->size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) ExpectSameBits(expected[i], (*all)[i]);
}

TEST(RawStore, CreatedUtcGivenIsKept) {
  test::TempDir dir;
  RawStoreInfo info = MakeInfo(1);
  info.created_utc = "2001-02-03T04:05:06Z";
  ASSERT_TRUE(RawStoreWriter::Create(dir.File("a.sqlite"), info).ok());
  auto reader = RawStoreReader::Open(dir.File("a.sqlite"));
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->info().created_utc, "2001-02-03T04:05:06Z");
  EXPECT_EQ((*reader)->num_frame_sets(), 0);
  EXPECT_TRUE((*reader)->ReadAll()->empty());
}

// The file is what the schema comment in raw_store.cc says, read with nothing but SQLite and
// an independent little-endian decoder.
TEST(RawStore, PlainSqliteReadsTheDocumentedSchema) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  FrameSet2D set = SimpleFrameSet(3, 2, 2);
  set.cameras[1].present = false;
  set.cameras[1].centroids.clear();
  set.cameras[0].centroids[1].quality = CentroidQuality::kMerged;
  {
    auto writer = RawStoreWriter::Create(path, MakeInfo(2));
    ASSERT_TRUE(writer.ok()) << writer.message();
    ASSERT_TRUE((*writer)->Append(set).ok());
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  auto query = [&](const char* sql, auto&& row) {
    sqlite3_stmt* statement = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db, sql, -1, &statement, nullptr), SQLITE_OK) << sql;
    while (sqlite3_step(statement) == SQLITE_ROW) row(statement);
    sqlite3_finalize(statement);
  };
  auto text = [](sqlite3_stmt* s, int column) {
    return std::string(reinterpret_cast<const char*>(sqlite3_column_text(s, column)));
  };
  query("PRAGMA journal_mode", [&](sqlite3_stmt* s) { EXPECT_EQ(text(s, 0), "wal"); });
  query("PRAGMA application_id",
        [&](sqlite3_stmt* s) { EXPECT_EQ(sqlite3_column_int(s, 0), 0x4D435253); });
  std::map<std::string, std::string> info;
  query("SELECT key, value FROM info", [&](sqlite3_stmt* s) { info[text(s, 0)] = text(s, 1); });
  EXPECT_EQ(info["schema_version"], "1");
  EXPECT_EQ(info["kind"], "wand");
  EXPECT_EQ(info["rate_hz"], "119.88");
  std::vector<std::string> names;
  query("SELECT name FROM cameras ORDER BY camera",
        [&](sqlite3_stmt* s) { names.push_back(text(s, 0)); });
  EXPECT_EQ(names, (std::vector<std::string>{"cam_0", "cam_1"}));
  query("SELECT idx, rig_time_ns FROM frame_sets", [&](sqlite3_stmt* s) {
    EXPECT_EQ(sqlite3_column_int64(s, 0), 3);
    EXPECT_EQ(sqlite3_column_int64(s, 1), set.rig_time_ns);
  });
  int rows = 0;
  query(
      "SELECT camera, present, frame_id, device_timestamp_ns, centroids FROM camera_frames "
      "WHERE frame_set = 3 ORDER BY camera",
      [&](sqlite3_stmt* s) {
        const auto camera = static_cast<size_t>(sqlite3_column_int(s, 0));
        ASSERT_LT(camera, 2u);
        const CameraCentroids& truth = set.cameras[camera];
        EXPECT_EQ(sqlite3_column_int(s, 1), truth.present ? 1 : 0);
        EXPECT_EQ(sqlite3_column_int64(s, 2), truth.frame_id);
        EXPECT_EQ(sqlite3_column_int64(s, 3), truth.device_timestamp_ns);
        EXPECT_EQ(sqlite3_column_type(s, 4), SQLITE_BLOB);  // Empty lists too, never NULL.
        const auto* blob = static_cast<const unsigned char*>(sqlite3_column_blob(s, 4));
        const int bytes = sqlite3_column_bytes(s, 4);
        ASSERT_EQ(bytes, static_cast<int>(29 * truth.centroids.size()));
        for (size_t k = 0; k < truth.centroids.size(); ++k) {
          const unsigned char* p = blob + 29 * k;
          auto le = [&](int offset, int size) {
            uint64_t v = 0;
            for (int b = size - 1; b >= 0; --b) v = (v << 8) | p[offset + b];
            return v;
          };
          const Centroid& c = truth.centroids[k];
          EXPECT_EQ(le(0, 8), std::bit_cast<uint64_t>(c.x_px));
          EXPECT_EQ(le(8, 8), std::bit_cast<uint64_t>(c.y_px));
          EXPECT_EQ(le(16, 4), std::bit_cast<uint32_t>(c.area_px));
          EXPECT_EQ(le(20, 4), std::bit_cast<uint32_t>(c.peak));
          EXPECT_EQ(le(24, 4), std::bit_cast<uint32_t>(c.roundness));
          EXPECT_EQ(p[28], static_cast<unsigned char>(c.quality));
        }
        ++rows;
      });
  EXPECT_EQ(rows, 2);
  sqlite3_close(db);
}

TEST(RawStore, SecondConnectionSeesCommittedFrameSetsWhileWriterIsOpen) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  RawStoreOptions options;
  options.frame_sets_per_transaction = 1000;  // Only Flush commits.
  auto writer = RawStoreWriter::Create(path, MakeInfo(3), options);
  ASSERT_TRUE(writer.ok()) << writer.message();
  for (int64_t i = 0; i < 10; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 3, 4)).ok());
  ASSERT_TRUE((*writer)->Flush().ok());
  for (int64_t i = 10; i < 15; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 3, 4)).ok());

  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->num_frame_sets(), 10);
  EXPECT_EQ(ReadIndices(**reader), Range(0, 10));  // The open transaction is not visible.

  ASSERT_TRUE((*writer)->Flush().ok());
  EXPECT_EQ(ReadIndices(**reader), Range(0, 15));  // Each ForEach reads the latest commit.
  auto all = (*reader)->ReadAll();
  ASSERT_TRUE(all.ok());
  ExpectSameBits(SimpleFrameSet(14, 3, 4), all->back());

  // The writer goes on while a reader is open (WAL readers do not block writers).
  for (int64_t i = 15; i < 20; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 3, 4)).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_EQ(ReadIndices(**reader), Range(0, 20));
}

TEST(RawStore, WriterDestroyedWithoutCloseKeepsEveryFrameSet) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  {
    RawStoreOptions options;
    options.frame_sets_per_transaction = 7;
    auto writer = RawStoreWriter::Create(path, MakeInfo(2), options);
    ASSERT_TRUE(writer.ok()) << writer.message();
    for (int64_t i = 0; i < 30; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 2, 3)).ok());
    ASSERT_TRUE((*writer)->Flush().ok());
    for (int64_t i = 30; i < 33; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 2, 3)).ok());
  }  // No Close(): the destructor commits.
  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ(ReadIndices(**reader), Range(0, 33));
}

// A real crash: the writing process is killed with SIGKILL after a Flush, with more frame
// sets in an open transaction. Everything flushed must read back, nothing else.
TEST(RawStore, KilledWriterLeavesFlushedFrameSetsReadable) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(ready[0]);
    RawStoreOptions options;
    options.frame_sets_per_transaction = 1'000'000;  // Only Flush commits.
    auto writer = RawStoreWriter::Create(path, MakeInfo(8), options);
    if (!writer.ok()) _exit(2);
    for (int64_t i = 0; i < 250; ++i) {
      if (!(*writer)->Append(SimpleFrameSet(i, 8, 40)).ok()) _exit(3);
    }
    if (!(*writer)->Flush().ok()) _exit(4);
    for (int64_t i = 250; i < 300; ++i) {
      if (!(*writer)->Append(SimpleFrameSet(i, 8, 40)).ok()) _exit(5);
    }
    const char byte = 1;
    if (write(ready[1], &byte, 1) != 1) _exit(6);
    for (;;) pause();  // Killed here, in the middle of a transaction.
  }
  close(ready[1]);
  char byte = 0;
  const ssize_t got = read(ready[0], &byte, 1);
  close(ready[0]);
  kill(child, SIGKILL);
  int wait_status = 0;
  ASSERT_EQ(waitpid(child, &wait_status, 0), child);
  ASSERT_EQ(got, 1) << "child failed with exit code " << WEXITSTATUS(wait_status);
  ASSERT_TRUE(WIFSIGNALED(wait_status));
  // The crash left the write-ahead log behind: the flushed frame sets are in it.
  EXPECT_TRUE(std::filesystem::exists(path + "-wal"));

  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->num_frame_sets(), 250);
  auto all = (*reader)->ReadAll();
  ASSERT_TRUE(all.ok()) << all.message();
  ASSERT_EQ(all->size(), 250u);
  for (int64_t i = 0; i < 250; i += 49) {
    ExpectSameBits(SimpleFrameSet(i, 8, 40), (*all)[static_cast<size_t>(i)]);
  }
}

TEST(RawStore, ExistingPathIsRefusedAndLeftAlone) {
  test::TempDir dir;
  const std::string path = dir.Write("take.sqlite", "precious");
  auto writer = RawStoreWriter::Create(path, MakeInfo(1));
  ASSERT_FALSE(writer.ok());
  EXPECT_THAT(writer.message(), HasSubstr(path));
  EXPECT_THAT(writer.message(), HasSubstr("already exists"));
  EXPECT_EQ(test::ReadText(path), "precious");

  // An existing store as well.
  const std::string store = dir.File("store.sqlite");
  ASSERT_TRUE(RawStoreWriter::Create(store, MakeInfo(1)).ok());
  auto again = RawStoreWriter::Create(store, MakeInfo(1));
  ASSERT_FALSE(again.ok());
  EXPECT_THAT(again.message(), HasSubstr(store));
}

TEST(RawStore, UncreatableFileIsAnErrorNamingIt) {
  test::TempDir dir;
  const std::string path = dir.File("no/such/folder/raw.sqlite");
  auto writer = RawStoreWriter::Create(path, MakeInfo(1));
  ASSERT_FALSE(writer.ok());
  EXPECT_THAT(writer.message(), HasSubstr(path));
  EXPECT_THAT(writer.message(), HasSubstr("cannot create"));
}

TEST(RawStore, BadInfoAndOptionsAreRefused) {
  test::TempDir dir;
  EXPECT_THAT(RawStoreWriter::Create(dir.File("a"), MakeInfo(0)).message(),
              HasSubstr("camera_names"));
  RawStoreInfo info = MakeInfo(1);
  info.rate_hz = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(RawStoreWriter::Create(dir.File("b"), info).message(), HasSubstr("rate_hz"));
  RawStoreOptions options;
  options.frame_sets_per_transaction = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("frame_sets_per_transaction"));
  options = {};
  options.max_file_bytes = -1;
  EXPECT_THAT(options.Check().message(), HasSubstr("max_file_bytes"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("a")));  // Nothing was created.
}

TEST(RawStore, MissingFileIsAnErrorNamingIt) {
  test::TempDir dir;
  const std::string path = dir.File("missing.sqlite");
  auto reader = RawStoreReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.message(), HasSubstr(path));
  EXPECT_THAT(reader.message(), HasSubstr("no such file"));
  EXPECT_FALSE(std::filesystem::exists(path));  // Opening to read never creates.
}

TEST(RawStore, NonSqliteFileIsAnErrorNamingIt) {
  test::TempDir dir;
  const std::string path =
      dir.Write("notes.sqlite", std::string(8192, 'x') + "this is not a database");
  auto reader = RawStoreReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.message(), HasSubstr(path));
  EXPECT_THAT(reader.message(), HasSubstr("not an SQLite database"));
}

TEST(RawStore, OtherSqliteDatabaseIsNotARawStore) {
  test::TempDir dir;
  const std::string path = dir.File("other.sqlite");
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(
      sqlite3_exec(db, "CREATE TABLE t(x); INSERT INTO t VALUES(1);", nullptr, nullptr, nullptr),
      SQLITE_OK);
  sqlite3_close(db);
  auto reader = RawStoreReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.message(), HasSubstr(path));
  EXPECT_THAT(reader.message(), HasSubstr("not a mocap raw store"));
}

TEST(RawStore, NewerSchemaIsRefused) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  ASSERT_TRUE(RawStoreWriter::Create(path, MakeInfo(1)).ok());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "UPDATE info SET value = '2' WHERE key = 'schema_version'", nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto reader = RawStoreReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.message(), HasSubstr(path));
  EXPECT_THAT(reader.message(), HasSubstr("schema version 2 is newer"));
}

TEST(RawStore, CorruptFileIsAnErrorNamingIt) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  {
    auto writer = RawStoreWriter::Create(path, MakeInfo(4));
    ASSERT_TRUE(writer.ok());
    for (int64_t i = 0; i < 400; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 4, 20)).ok());
  }
  // Overwrite the second half of the file (data and index pages) with garbage.
  const auto size = std::filesystem::file_size(path);
  ASSERT_GT(size, 100'000u);
  {
    std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(static_cast<std::streamoff>(size / 2));
    const std::string garbage(size / 2, '\xA5');
    file.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  Status status;
  auto reader = RawStoreReader::Open(path);
  if (!reader.ok()) {
    status = reader.status();
  } else {
    status = (*reader)->ForEach([](const FrameSet2D&) { return Status::Ok(); });
  }
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr(path));
  EXPECT_THAT(status.message(), HasSubstr("corrupt"));
}

TEST(RawStore, CorruptCentroidBlobIsAnErrorNamingFileAndFrameSet) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  {
    auto writer = RawStoreWriter::Create(path, MakeInfo(2));
    ASSERT_TRUE(writer.ok());
    for (int64_t i = 0; i < 5; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 2, 3)).ok());
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "UPDATE camera_frames SET centroids = x'0102' "
                         "WHERE frame_set = 3 AND camera = 1",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  int visited = 0;
  Status s = (*reader)->ForEach([&](const FrameSet2D&) {
    ++visited;
    return Status::Ok();
  });
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr(path));
  EXPECT_THAT(s.message(), HasSubstr("frame set 3"));
  EXPECT_EQ(visited, 3);  // Frame sets before the bad one were delivered, in order.
}

TEST(RawStore, VisitErrorStopsForEach) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  {
    auto writer = RawStoreWriter::Create(path, MakeInfo(1));
    ASSERT_TRUE(writer.ok());
    for (int64_t i = 0; i < 10; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 1, 1)).ok());
  }
  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok());
  int visited = 0;
  Status s = (*reader)->ForEach([&](const FrameSet2D& set) {
    ++visited;
    return set.index == 4 ? Status::Error("stop at 4") : Status::Ok();
  });
  EXPECT_EQ(s.message(), "stop at 4");
  EXPECT_EQ(visited, 5);
}

TEST(RawStore, WrongCameraCountAndDuplicateIndexAreRefused) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  RawStoreOptions options;
  options.frame_sets_per_transaction = 100;
  auto writer = RawStoreWriter::Create(path, MakeInfo(3), options);
  ASSERT_TRUE(writer.ok());
  Status wrong = (*writer)->Append(SimpleFrameSet(0, 2, 1));
  EXPECT_THAT(wrong.message(), HasSubstr(path));
  EXPECT_THAT(wrong.message(), HasSubstr("has 2 cameras"));
  ASSERT_TRUE((*writer)->Append(SimpleFrameSet(0, 3, 1)).ok());
  ASSERT_TRUE((*writer)->Append(SimpleFrameSet(1, 3, 1)).ok());
  Status duplicate = (*writer)->Append(SimpleFrameSet(1, 3, 2));
  EXPECT_THAT(duplicate.message(), HasSubstr("frame set index 1 is already stored"));
  // The refused frame set costs nothing else: the open transaction goes on.
  ASSERT_TRUE((*writer)->Append(SimpleFrameSet(2, 3, 1)).ok());
  EXPECT_EQ((*writer)->frame_sets_written(), 3);
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_FALSE((*writer)->Append(SimpleFrameSet(3, 3, 1)).ok());  // After Close.

  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok());
  auto all = (*reader)->ReadAll();
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 3u);
  ExpectSameBits(SimpleFrameSet(1, 3, 1), (*all)[1]);
}

// A full disk, emulated by a size limit (SQLite's max_page_count): Append reports it naming
// the file, and what was flushed before stays readable.
TEST(RawStore, DiskFullComesBackFromAppendAndKeepsFlushedFrameSets) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  RawStoreOptions options;
  options.frame_sets_per_transaction = 1000;
  options.max_file_bytes = 512 * 1024;
  auto writer = RawStoreWriter::Create(path, MakeInfo(8), options);
  ASSERT_TRUE(writer.ok()) << writer.message();
  // About 10 KB per frame set: 20 fit easily.
  for (int64_t i = 0; i < 20; ++i) ASSERT_TRUE((*writer)->Append(SimpleFrameSet(i, 8, 40)).ok());
  ASSERT_TRUE((*writer)->Flush().ok());
  Status failure;
  int64_t i = 20;
  for (; i < 1000 && failure.ok(); ++i) failure = (*writer)->Append(SimpleFrameSet(i, 8, 40));
  ASSERT_FALSE(failure.ok()) << "the size limit never hit";
  EXPECT_THAT(failure.message(), HasSubstr(path));
  EXPECT_THAT(failure.message(), HasSubstr("disk full"));
  EXPECT_THAT(failure.message(), HasSubstr("lost"));
  EXPECT_EQ((*writer)->frame_sets_written(), 20);
  // The lost transaction is gone; the writer closes cleanly.
  EXPECT_TRUE((*writer)->Close().ok());

  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.message();
  auto all = (*reader)->ReadAll();
  ASSERT_TRUE(all.ok()) << all.message();
  std::vector<int64_t> indices;
  for (const FrameSet2D& set : *all) indices.push_back(set.index);
  EXPECT_EQ(indices, Range(0, 20));
  ExpectSameBits(SimpleFrameSet(19, 8, 40), (*all)[19]);
}

TEST(RawStore, AppendAllocatesNothingInSteadyState) {
  test::TempDir dir;
  RawStoreOptions options;
  options.frame_sets_per_transaction = 50;
  auto writer = RawStoreWriter::Create(dir.File("raw.sqlite"), MakeInfo(8), options);
  ASSERT_TRUE(writer.ok());
  std::vector<FrameSet2D> sets;
  for (int64_t i = 0; i < 400; ++i) sets.push_back(SimpleFrameSet(i, 8, 40));
  for (int64_t i = 0; i < 100; ++i)
    ASSERT_TRUE((*writer)->Append(sets[static_cast<size_t>(i)]).ok());
  // SQLite's own allocations go through malloc, not operator new, and are not counted.
  alloc_test::AllocationCounter counter;
  bool all_ok = true;
  for (size_t i = 100; i < sets.size(); ++i) all_ok = (*writer)->Append(sets[i]).ok() && all_ok;
  const int64_t allocations = counter.Stop();
  EXPECT_TRUE(all_ok);
  EXPECT_EQ(allocations, 0);
}

// Not a timing assertion: prints the write rate for a typical rig (8 cameras x 40 centroids).
TEST(RawStore, WriteSpeedFor8CamerasWith40Centroids) {
  test::TempDir dir;
  const std::string path = dir.File("raw.sqlite");
  constexpr int kFrameSets = 3000;
  std::vector<FrameSet2D> sets;
  for (int64_t i = 0; i < 16; ++i) sets.push_back(SimpleFrameSet(i, 8, 40));
  auto writer = RawStoreWriter::Create(path, MakeInfo(8));
  ASSERT_TRUE(writer.ok());
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kFrameSets; ++i) {
    FrameSet2D& set = sets[static_cast<size_t>(i % 16)];
    set.index = i;
    ASSERT_TRUE((*writer)->Append(set).ok());
  }
  ASSERT_TRUE((*writer)->Close().ok());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double rate = kFrameSets / seconds;
  const double bytes_per_set = static_cast<double>(std::filesystem::file_size(path)) / kFrameSets;
  std::printf(
      "[ figures  ] raw store: %d frame sets of 8 cameras x 40 centroids in %.3f s = "
      "%.0f frame sets/s (%.1f x a 120 Hz rig), %.0f bytes per frame set on disk\n",
      kFrameSets, seconds, rate, rate / 120.0, bytes_per_set);
  ::testing::Test::RecordProperty("frame_sets_per_second", static_cast<int>(rate));
  auto reader = RawStoreReader::Open(path);
  ASSERT_TRUE(reader.ok());
  const auto read_start = std::chrono::steady_clock::now();
  int64_t centroids = 0;
  ASSERT_TRUE((*reader)
                  ->ForEach([&](const FrameSet2D& set) {
                    for (const auto& camera : set.cameras) centroids += camera.centroids.size();
                    return Status::Ok();
                  })
                  .ok());
  const double read_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - read_start).count();
  EXPECT_EQ(centroids, int64_t{kFrameSets} * 8 * 40);
  std::printf("[ figures  ] raw store: read back at %.0f frame sets/s\n",
              kFrameSets / read_seconds);
}

}  // namespace
}  // namespace mocap::acquisition
