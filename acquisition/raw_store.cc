// SPDX-License-Identifier: Apache-2.0
// The SQLite raw store of a take: writer (WAL, batched transactions, packed centroids) and
// reader.
//
// Schema (version 1). The database carries PRAGMA application_id = 0x4D435253 ("MCRS") so a
// reader can tell a raw store from any other SQLite file.
//
//   info(key TEXT PRIMARY KEY, value TEXT NOT NULL)
//       schema_version  "1"; a reader refuses a newer one.
//       kind            what the take is: "wand", "floor", "capture", ...
//       rate_hz         nominal frame-set rate, shortest round-trip decimal text.
//       created_utc     ISO 8601, e.g. 2024-05-01T12:00:00Z.
//   cameras(camera INTEGER PRIMARY KEY, name TEXT NOT NULL)
//       camera i of every frame set, 0..N-1 without gaps.
//   frame_sets(idx INTEGER PRIMARY KEY, rig_time_ns INTEGER NOT NULL)
//       FrameSet2D::index and ::rig_time_ns.
//   camera_frames(frame_set INTEGER NOT NULL, camera INTEGER NOT NULL,
//                 present INTEGER NOT NULL, frame_id INTEGER NOT NULL,
//                 device_timestamp_ns INTEGER NOT NULL, centroids BLOB NOT NULL,
//                 PRIMARY KEY(frame_set, camera))
//       one row per camera and frame set, absent cameras included (present = 0), so a frame
//       set reads back exactly as it was appended.
//
// A centroids BLOB is the camera frame's centroids back to back, 29 bytes each, little-endian:
//   x_px float64, y_px float64, area_px float32, peak float32, roundness float32,
//   quality uint8 (CentroidQuality). An empty list is a zero-length BLOB.
// One BLOB per camera frame rather than one row per centroid keeps appends to a few inserts per
// frame set and the file compact (about 29 bytes per centroid plus SQLite's row overhead).
//
// Durability: journal_mode=WAL with synchronous=NORMAL. A commit is an append to the WAL
// without fsync, so it survives the process being killed; a power loss may lose the last
// commits but never leaves a broken database. Readers on other connections see every
// committed frame set while the writer is still appending (WAL readers do not block writers).
#include "acquisition/raw_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <system_error>
#include <utility>

#include <spdlog/spdlog.h>
#include <sqlite3.h>

#include "core/number_text.h"

namespace mocap::acquisition {
namespace {

constexpr int kSchemaVersion = 1;
constexpr int32_t kApplicationId = 0x4D435253;  // "MCRS": mocap raw store.
constexpr size_t kCentroidBytes = 8 + 8 + 4 + 4 + 4 + 1;
constexpr uint8_t kMaxQuality = static_cast<uint8_t>(CentroidQuality::kFitted);
// A reader waits this long for a writer's brief exclusive moments (WAL recovery, checkpoint).
constexpr int kBusyTimeoutMs = 5000;

constexpr const char* kCreateSchemaSql = R"sql(
CREATE TABLE info(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE cameras(camera INTEGER PRIMARY KEY, name TEXT NOT NULL);
CREATE TABLE frame_sets(idx INTEGER PRIMARY KEY, rig_time_ns INTEGER NOT NULL);
CREATE TABLE camera_frames(
  frame_set INTEGER NOT NULL,
  camera INTEGER NOT NULL,
  present INTEGER NOT NULL,
  frame_id INTEGER NOT NULL,
  device_timestamp_ns INTEGER NOT NULL,
  centroids BLOB NOT NULL,
  PRIMARY KEY(frame_set, camera));
)sql";

std::shared_ptr<spdlog::logger> Log() {
  static auto logger = [] {
    auto existing = spdlog::get("acquisition.raw_store");
    if (existing) return existing;
    auto l = spdlog::default_logger()->clone("acquisition.raw_store");
    spdlog::register_logger(l);
    return l;
  }();
  return logger;
}

struct StatementDeleter {
  void operator()(sqlite3_stmt* statement) const { sqlite3_finalize(statement); }
};
using Statement = std::unique_ptr<sqlite3_stmt, StatementDeleter>;

// A user-facing name for an SQLite result code: the part of the message that says what to do.
std::string DescribeCode(int code) {
  switch (code & 0xff) {
    case SQLITE_FULL:
      return "disk full";
    case SQLITE_IOERR:
      return "I/O error";
    case SQLITE_CORRUPT:
      return "corrupt database";
    case SQLITE_NOTADB:
      return "not an SQLite database";
    case SQLITE_CANTOPEN:
      return "cannot open";
    case SQLITE_READONLY:
      return "read-only";
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return "locked by another program";
    case SQLITE_CONSTRAINT:
      return "constraint violated";
    default:
      return "SQLite error";
  }
}

Status ErrorFor(const std::string& path, sqlite3* db, int code, const std::string& what) {
  std::string message = "raw store: " + path + ": " + DescribeCode(code);
  if (!what.empty()) message += " while " + what;
  message += " (";
  message += db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(code);
  message += ")";
  return Status::Error(std::move(message));
}

// Steps a statement that returns no rows and resets it for the next use. The message of a
// failure is read before the reset, which keeps the code but may reword the message.
int RunOnce(sqlite3_stmt* statement) {
  const int code = sqlite3_step(statement);
  sqlite3_reset(statement);
  return code == SQLITE_DONE || code == SQLITE_ROW ? SQLITE_OK : code;
}

std::string UtcNowIso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

// Little-endian stores and loads, whatever the host's byte order.
template <typename Unsigned>
uint8_t* PutLittleEndian(uint8_t* out, Unsigned value) {
  for (size_t i = 0; i < sizeof(Unsigned); ++i) {
    out[i] = static_cast<uint8_t>(value >> (8 * i));
  }
  return out + sizeof(Unsigned);
}

template <typename Unsigned>
Unsigned GetLittleEndian(const uint8_t* in) {
  Unsigned value = 0;
  for (size_t i = 0; i < sizeof(Unsigned); ++i) {
    value |= static_cast<Unsigned>(static_cast<Unsigned>(in[i]) << (8 * i));
  }
  return value;
}

// Bit patterns are kept as they are (NaN payloads, signed zeros): the store is lossless.
void PackCentroids(const std::vector<Centroid>& centroids, std::vector<uint8_t>* blob) {
  blob->resize(centroids.size() * kCentroidBytes);  // Reuses the capacity once it has grown.
  uint8_t* out = blob->data();
  for (const Centroid& c : centroids) {
    out = PutLittleEndian(out, std::bit_cast<uint64_t>(c.x_px));
    out = PutLittleEndian(out, std::bit_cast<uint64_t>(c.y_px));
    out = PutLittleEndian(out, std::bit_cast<uint32_t>(c.area_px));
    out = PutLittleEndian(out, std::bit_cast<uint32_t>(c.peak));
    out = PutLittleEndian(out, std::bit_cast<uint32_t>(c.roundness));
    *out++ = static_cast<uint8_t>(c.quality);
  }
}

// False when the BLOB is not a whole number of centroids or holds an unknown quality.
bool UnpackCentroids(const uint8_t* blob, size_t bytes, std::vector<Centroid>* centroids) {
  if (bytes % kCentroidBytes != 0) return false;
  centroids->resize(bytes / kCentroidBytes);
  const uint8_t* in = blob;
  for (Centroid& c : *centroids) {
    c.x_px = std::bit_cast<double>(GetLittleEndian<uint64_t>(in));
    c.y_px = std::bit_cast<double>(GetLittleEndian<uint64_t>(in + 8));
    c.area_px = std::bit_cast<float>(GetLittleEndian<uint32_t>(in + 16));
    c.peak = std::bit_cast<float>(GetLittleEndian<uint32_t>(in + 20));
    c.roundness = std::bit_cast<float>(GetLittleEndian<uint32_t>(in + 24));
    if (in[28] > kMaxQuality) return false;
    c.quality = static_cast<CentroidQuality>(in[28]);
    in += kCentroidBytes;
  }
  return true;
}

int BindBlob(sqlite3_stmt* statement, int column, const std::vector<uint8_t>& blob) {
  // A null pointer would bind SQL NULL; an empty list is a zero-length BLOB.
  if (blob.empty()) return sqlite3_bind_zeroblob(statement, column, 0);
  return sqlite3_bind_blob(statement, column, blob.data(), static_cast<int>(blob.size()),
                           SQLITE_STATIC);
}

bool ParseInt(const std::string& text, int64_t* value) {
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

bool ParseDouble(const std::string& text, double* value) {
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

void RemoveDatabaseFiles(const std::string& path) {
  std::error_code ignored;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::filesystem::remove(path + suffix, ignored);
  }
}

}  // namespace

Status RawStoreOptions::Check() const {
  if (frame_sets_per_transaction < 1) {
    return Status::Error("raw store: frame_sets_per_transaction must be >= 1, got " +
                         std::to_string(frame_sets_per_transaction));
  }
  if (max_file_bytes < 0) {
    return Status::Error("raw store: max_file_bytes must be >= 0 (0: no limit), got " +
                         std::to_string(max_file_bytes));
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------------
// Writer

StatusOr<std::unique_ptr<RawStoreWriter>> RawStoreWriter::Create(const std::string& path,
                                                                 const RawStoreInfo& info,
                                                                 const RawStoreOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  if (path.empty()) return Status::Error("raw store: empty path");
  if (info.camera_names.empty() || info.camera_names.size() > kMaxCameras) {
    return Status::Error("raw store: " + path + ": info.camera_names must name 1.." +
                         std::to_string(kMaxCameras) + " cameras, got " +
                         std::to_string(info.camera_names.size()));
  }
  if (!std::isfinite(info.rate_hz) || info.rate_hz < 0) {
    return Status::Error("raw store: " + path + ": info.rate_hz must be finite and >= 0, got " +
                         std::to_string(info.rate_hz));
  }
  // SQLite would replay a WAL left by an earlier database of the same name into the new one.
  std::error_code exists_error;
  if (std::filesystem::exists(path + "-wal", exists_error)) {
    return Status::Error("raw store: " + path + ": a write-ahead log " + path +
                         "-wal of an earlier database is in the way; move it away");
  }
  // O_EXCL makes "never overwrite a take" atomic; SQLite opens the empty file as a new database.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int error = errno;
    if (error == EEXIST) {
      return Status::Error("raw store: " + path +
                           ": already exists (a take is never overwritten: choose a new path)");
    }
    return Status::Error("raw store: " + path + ": cannot create (" + std::strerror(error) + ")");
  }
  ::close(fd);

  std::unique_ptr<RawStoreWriter> writer(new RawStoreWriter());
  writer->path_ = path;
  writer->options_ = options;
  writer->num_cameras_ = static_cast<int>(info.camera_names.size());
  Status status = [&]() -> Status {
    sqlite3*& db = writer->db_;
    int code = sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr);
    if (code != SQLITE_OK) return ErrorFor(path, db, code, "opening");
    sqlite3_extended_result_codes(db, 1);

    auto exec = [&](const std::string& sql, const std::string& what) -> Status {
      const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr);
      return rc == SQLITE_OK ? Status::Ok() : ErrorFor(path, db, rc, what);
    };
    // journal_mode answers with the mode it got: a file system without shared memory may
    // refuse WAL, and the store's crash guarantees depend on it.
    {
      sqlite3_stmt* raw = nullptr;
      code = sqlite3_prepare_v2(db, "PRAGMA journal_mode=WAL", -1, &raw, nullptr);
      Statement journal(raw);
      if (code != SQLITE_OK) return ErrorFor(path, db, code, "setting WAL mode");
      code = sqlite3_step(journal.get());
      if (code != SQLITE_ROW) return ErrorFor(path, db, code, "setting WAL mode");
      const auto* mode = reinterpret_cast<const char*>(sqlite3_column_text(journal.get(), 0));
      if (mode == nullptr || std::strcmp(mode, "wal") != 0) {
        return Status::Error("raw store: " + path +
                             ": the file system does not support SQLite's WAL mode (got " +
                             (mode != nullptr ? mode : "nothing") + ")");
      }
    }
    if (Status s = exec("PRAGMA synchronous=NORMAL", "setting synchronous=NORMAL"); !s.ok()) {
      return s;
    }
    if (Status s = exec("PRAGMA application_id=" + std::to_string(kApplicationId),
                        "setting the application id");
        !s.ok()) {
      return s;
    }
    if (options.max_file_bytes > 0) {
      const int64_t page_bytes = 4096;  // SQLite's default page size, which we keep.
      const int64_t pages = std::max<int64_t>(1, options.max_file_bytes / page_bytes);
      if (Status s = exec("PRAGMA page_size=" + std::to_string(page_bytes) +
                              ";PRAGMA max_page_count=" + std::to_string(pages),
                          "setting the size limit");
          !s.ok()) {
        return s;
      }
    }
    if (Status s = exec(std::string("BEGIN;") + kCreateSchemaSql, "creating the schema"); !s.ok()) {
      return s;
    }
    {
      sqlite3_stmt* raw = nullptr;
      code =
          sqlite3_prepare_v2(db, "INSERT INTO info(key, value) VALUES(?1, ?2)", -1, &raw, nullptr);
      Statement insert(raw);
      if (code != SQLITE_OK) return ErrorFor(path, db, code, "writing the info");
      std::string rate_text;
      AppendShortestDouble(rate_text, info.rate_hz);
      const std::pair<const char*, std::string> rows[] = {
          {"schema_version", std::to_string(kSchemaVersion)},
          {"kind", info.kind},
          {"rate_hz", rate_text},
          {"created_utc", info.created_utc.empty() ? UtcNowIso8601() : info.created_utc},
      };
      for (const auto& [key, value] : rows) {
        sqlite3_bind_text(insert.get(), 1, key, -1, SQLITE_STATIC);
        sqlite3_bind_text(insert.get(), 2, value.c_str(), static_cast<int>(value.size()),
                          SQLITE_TRANSIENT);
        if ((code = RunOnce(insert.get())) != SQLITE_OK) {
          return ErrorFor(path, db, code, "writing the info");
        }
      }
    }
    {
      sqlite3_stmt* raw = nullptr;
      code = sqlite3_prepare_v2(db, "INSERT INTO cameras(camera, name) VALUES(?1, ?2)", -1, &raw,
                                nullptr);
      Statement insert(raw);
      if (code != SQLITE_OK) return ErrorFor(path, db, code, "writing the cameras");
      for (size_t i = 0; i < info.camera_names.size(); ++i) {
        const std::string& name = info.camera_names[i];
        sqlite3_bind_int64(insert.get(), 1, static_cast<int64_t>(i));
        sqlite3_bind_text(insert.get(), 2, name.c_str(), static_cast<int>(name.size()),
                          SQLITE_TRANSIENT);
        if ((code = RunOnce(insert.get())) != SQLITE_OK) {
          return ErrorFor(path, db, code, "writing the cameras");
        }
      }
    }
    if (Status s = exec("COMMIT", "creating the schema"); !s.ok()) return s;

    // Prepared once, reused for every frame set (SQLITE_PREPARE_PERSISTENT: long-lived).
    const std::pair<sqlite3_stmt**, const char*> statements[] = {
        {&writer->begin_, "BEGIN"},
        {&writer->commit_, "COMMIT"},
        {&writer->rollback_, "ROLLBACK"},
        {&writer->insert_frame_set_, "INSERT INTO frame_sets(idx, rig_time_ns) VALUES(?1, ?2)"},
        {&writer->insert_camera_frame_,
         "INSERT INTO camera_frames(frame_set, camera, present, frame_id, device_timestamp_ns, "
         "centroids) VALUES(?1, ?2, ?3, ?4, ?5, ?6)"},
    };
    for (const auto& [statement, sql] : statements) {
      code = sqlite3_prepare_v3(db, sql, -1, SQLITE_PREPARE_PERSISTENT, statement, nullptr);
      if (code != SQLITE_OK) return ErrorFor(path, db, code, "preparing statements");
    }
    return Status::Ok();
  }();
  if (!status.ok()) {
    writer->FinalizeStatements();
    sqlite3_close(writer->db_);
    writer->db_ = nullptr;
    RemoveDatabaseFiles(path);  // Ours: created above with O_EXCL.
    return status;
  }
  return writer;
}

RawStoreWriter::~RawStoreWriter() {
  if (db_ == nullptr) return;
  if (Status s = Close(); !s.ok()) Log()->error("{}", s.message());
}

Status RawStoreWriter::SqliteError(int code, const std::string& what) const {
  return ErrorFor(path_, db_, code, what);
}

Status RawStoreWriter::Abandon(Status error) {
  // SQLite rolls back by itself after some errors (a full disk among them); otherwise the
  // half-written transaction is dropped here so the file holds whole frame sets only.
  if (sqlite3_get_autocommit(db_) == 0) RunOnce(rollback_);
  const int lost = pending_;
  frame_sets_written_ -= lost;
  pending_ = 0;
  if (lost == 0) return error;
  return Status::Error(error.message() + "; the " + std::to_string(lost) +
                       " frame sets appended since the last flush are lost");
}

Status RawStoreWriter::Commit() {
  if (pending_ == 0) return Status::Ok();
  if (const int code = RunOnce(commit_); code != SQLITE_OK) {
    return Abandon(SqliteError(code, "committing"));
  }
  pending_ = 0;
  return Status::Ok();
}

void RawStoreWriter::FinalizeStatements() {
  for (sqlite3_stmt** statement :
       {&begin_, &commit_, &rollback_, &insert_frame_set_, &insert_camera_frame_}) {
    sqlite3_finalize(*statement);
    *statement = nullptr;
  }
}

Status RawStoreWriter::Append(const FrameSet2D& frame_set) {
  if (db_ == nullptr) return Status::Error("raw store: " + path_ + ": appending after Close()");
  if (frame_set.cameras.size() != static_cast<size_t>(num_cameras_)) {
    return Status::Error("raw store: " + path_ + ": frame set " + std::to_string(frame_set.index) +
                         " has " + std::to_string(frame_set.cameras.size()) +
                         " cameras but the store has " + std::to_string(num_cameras_));
  }
  if (pending_ == 0) {
    if (const int code = RunOnce(begin_); code != SQLITE_OK) {
      return SqliteError(code, "starting a transaction");
    }
  }
  // Built only on failure: a steady-state Append allocates nothing of its own.
  auto what = [&] { return "appending frame set " + std::to_string(frame_set.index); };
  sqlite3_bind_int64(insert_frame_set_, 1, frame_set.index);
  sqlite3_bind_int64(insert_frame_set_, 2, frame_set.rig_time_ns);
  if (const int code = RunOnce(insert_frame_set_); code != SQLITE_OK) {
    if ((code & 0xff) == SQLITE_CONSTRAINT) {
      // Nothing of this frame set was written; the transaction and its frame sets stand.
      if (pending_ == 0) RunOnce(rollback_);
      return Status::Error("raw store: " + path_ + ": frame set index " +
                           std::to_string(frame_set.index) + " is already stored");
    }
    return Abandon(SqliteError(code, what()));
  }
  sqlite3_bind_int64(insert_camera_frame_, 1, frame_set.index);
  for (int camera = 0; camera < num_cameras_; ++camera) {
    const CameraCentroids& frame = frame_set.cameras[static_cast<size_t>(camera)];
    PackCentroids(frame.centroids, &blob_);
    sqlite3_bind_int64(insert_camera_frame_, 2, camera);
    sqlite3_bind_int(insert_camera_frame_, 3, frame.present ? 1 : 0);
    sqlite3_bind_int64(insert_camera_frame_, 4, frame.frame_id);
    sqlite3_bind_int64(insert_camera_frame_, 5, frame.device_timestamp_ns);
    BindBlob(insert_camera_frame_, 6, blob_);
    const int code = RunOnce(insert_camera_frame_);
    // The message first: binding resets the connection's error state.
    Status error = code != SQLITE_OK ? SqliteError(code, what()) : Status::Ok();
    // The BLOB is bound SQLITE_STATIC: unbind before blob_ changes.
    sqlite3_bind_null(insert_camera_frame_, 6);
    if (!error.ok()) return Abandon(std::move(error));
  }
  ++pending_;
  ++frame_sets_written_;
  if (pending_ >= options_.frame_sets_per_transaction) return Commit();
  return Status::Ok();
}

Status RawStoreWriter::Flush() {
  if (db_ == nullptr) return Status::Error("raw store: " + path_ + ": flushing after Close()");
  return Commit();
}

Status RawStoreWriter::Close() {
  if (db_ == nullptr) return Status::Ok();
  Status status = Commit();
  FinalizeStatements();
  // The last connection to close checkpoints the WAL into the database and removes it.
  const int code = sqlite3_close(db_);
  if (code != SQLITE_OK && status.ok()) status = ErrorFor(path_, db_, code, "closing");
  if (code != SQLITE_OK) sqlite3_close_v2(db_);
  db_ = nullptr;
  return status;
}

// ---------------------------------------------------------------------------------------------
// Reader

StatusOr<std::unique_ptr<RawStoreReader>> RawStoreReader::Open(const std::string& path) {
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (path.empty() || !std::filesystem::exists(status)) {
    return Status::Error("raw store: " + path + ": no such file");
  }
  if (!std::filesystem::is_regular_file(status)) {
    return Status::Error("raw store: " + path + ": not a regular file");
  }
  std::unique_ptr<RawStoreReader> reader(new RawStoreReader());
  reader->path_ = path;
  const int code = sqlite3_open_v2(path.c_str(), &reader->db_, SQLITE_OPEN_READONLY, nullptr);
  if (code != SQLITE_OK) return ErrorFor(path, reader->db_, code, "opening");
  sqlite3_extended_result_codes(reader->db_, 1);
  sqlite3_busy_timeout(reader->db_, kBusyTimeoutMs);
  if (Status s = reader->ReadHeader(); !s.ok()) return s;
  return reader;
}

RawStoreReader::~RawStoreReader() { sqlite3_close_v2(db_); }

Status RawStoreReader::SqliteError(const std::string& what) const {
  // Called right after the failing call, before anything resets the connection's error.
  return ErrorFor(path_, db_, sqlite3_extended_errcode(db_), what);
}

Status RawStoreReader::ReadHeader() {
  const Status not_a_store =
      Status::Error("raw store: " + path_ + ": an SQLite database but not a mocap raw store");
  auto prepare = [&](const char* sql, Statement* statement) -> int {
    sqlite3_stmt* raw = nullptr;
    const int code = sqlite3_prepare_v2(db_, sql, -1, &raw, nullptr);
    statement->reset(raw);
    return code;
  };
  {
    // The first read of the file: a file that is not SQLite at all fails here.
    Statement id;
    int code = prepare("PRAGMA application_id", &id);
    if (code == SQLITE_OK) code = sqlite3_step(id.get());
    if (code != SQLITE_ROW) return SqliteError("reading the header");
    if (sqlite3_column_int(id.get(), 0) != kApplicationId) return not_a_store;
  }
  std::map<std::string, std::string> values;
  {
    Statement select;
    if (prepare("SELECT key, value FROM info", &select) != SQLITE_OK) return not_a_store;
    int code;
    while ((code = sqlite3_step(select.get())) == SQLITE_ROW) {
      const auto* key = reinterpret_cast<const char*>(sqlite3_column_text(select.get(), 0));
      const auto* value = reinterpret_cast<const char*>(sqlite3_column_text(select.get(), 1));
      if (key != nullptr) values[key] = value != nullptr ? value : "";
    }
    if (code != SQLITE_DONE) return SqliteError("reading the info table");
  }
  int64_t version = 0;
  if (!values.contains("schema_version") || !ParseInt(values["schema_version"], &version) ||
      version < 1) {
    return not_a_store;
  }
  if (version > kSchemaVersion) {
    return Status::Error("raw store: " + path_ + ": schema version " + std::to_string(version) +
                         " is newer than this program reads (" + std::to_string(kSchemaVersion) +
                         "): update mocap");
  }
  info_.kind = values["kind"];
  info_.created_utc = values["created_utc"];
  if (!ParseDouble(values["rate_hz"], &info_.rate_hz)) {
    return Status::Error("raw store: " + path_ + ": corrupt info: rate_hz is '" +
                         values["rate_hz"] + "'");
  }
  {
    Statement select;
    if (prepare("SELECT camera, name FROM cameras ORDER BY camera", &select) != SQLITE_OK) {
      return not_a_store;
    }
    int code;
    while ((code = sqlite3_step(select.get())) == SQLITE_ROW) {
      if (sqlite3_column_int64(select.get(), 0) !=
          static_cast<int64_t>(info_.camera_names.size())) {
        return Status::Error("raw store: " + path_ + ": corrupt cameras table (camera " +
                             std::to_string(info_.camera_names.size()) + " missing)");
      }
      const auto* name = reinterpret_cast<const char*>(sqlite3_column_text(select.get(), 1));
      info_.camera_names.emplace_back(name != nullptr ? name : "");
    }
    if (code != SQLITE_DONE) return SqliteError("reading the cameras table");
  }
  {
    Statement count;
    if (prepare("SELECT COUNT(*) FROM frame_sets", &count) != SQLITE_OK) return not_a_store;
    if (sqlite3_step(count.get()) != SQLITE_ROW) return SqliteError("counting frame sets");
    num_frame_sets_ = sqlite3_column_int64(count.get(), 0);
  }
  return Status::Ok();
}

Status RawStoreReader::ForEach(const std::function<Status(const FrameSet2D&)>& visit) const {
  // One statement is one read transaction: the frame sets form a consistent snapshot even
  // while a writer commits. Rows come in (frame set, camera) order from the primary keys.
  constexpr const char* kSql =
      "SELECT f.idx, f.rig_time_ns, c.camera, c.present, c.frame_id, c.device_timestamp_ns, "
      "c.centroids FROM frame_sets AS f LEFT JOIN camera_frames AS c ON c.frame_set = f.idx "
      "ORDER BY f.idx, c.camera";
  sqlite3_stmt* raw = nullptr;
  if (sqlite3_prepare_v2(db_, kSql, -1, &raw, nullptr) != SQLITE_OK) {
    return SqliteError("reading frame sets");
  }
  Statement select(raw);
  const size_t num_cameras = info_.camera_names.size();
  FrameSet2D frame_set;  // Reused: its centroid lists keep their capacity between frame sets.
  frame_set.cameras.resize(num_cameras);
  bool have_frame_set = false;
  size_t next_camera = 0;
  auto corrupt = [&](const std::string& what) {
    return Status::Error("raw store: " + path_ + ": corrupt frame set " +
                         std::to_string(frame_set.index) + ": " + what);
  };
  auto finish = [&]() -> Status {
    if (next_camera != num_cameras) {
      return corrupt("camera " + std::to_string(next_camera) + " missing");
    }
    return visit(frame_set);
  };
  int code;
  while ((code = sqlite3_step(select.get())) == SQLITE_ROW) {
    const int64_t index = sqlite3_column_int64(select.get(), 0);
    if (!have_frame_set || index != frame_set.index) {
      if (have_frame_set) {
        if (Status s = finish(); !s.ok()) return s;
      }
      have_frame_set = true;
      frame_set.index = index;
      frame_set.rig_time_ns = sqlite3_column_int64(select.get(), 1);
      next_camera = 0;
    }
    if (sqlite3_column_type(select.get(), 2) == SQLITE_NULL) continue;  // No camera rows.
    const int64_t camera = sqlite3_column_int64(select.get(), 2);
    if (camera != static_cast<int64_t>(next_camera) || next_camera >= num_cameras) {
      return corrupt("unexpected camera " + std::to_string(camera));
    }
    CameraCentroids& frame = frame_set.cameras[next_camera];
    frame.present = sqlite3_column_int(select.get(), 3) != 0;
    frame.frame_id = sqlite3_column_int64(select.get(), 4);
    frame.device_timestamp_ns = sqlite3_column_int64(select.get(), 5);
    const auto* blob = static_cast<const uint8_t*>(sqlite3_column_blob(select.get(), 6));
    const int bytes = sqlite3_column_bytes(select.get(), 6);
    if (!UnpackCentroids(blob, static_cast<size_t>(bytes), &frame.centroids)) {
      return corrupt("bad centroid data of camera " + std::to_string(camera));
    }
    ++next_camera;
  }
  if (code != SQLITE_DONE) return SqliteError("reading frame sets");
  if (have_frame_set) return finish();
  return Status::Ok();
}

StatusOr<std::vector<FrameSet2D>> RawStoreReader::ReadAll() const {
  std::vector<FrameSet2D> frame_sets;
  frame_sets.reserve(static_cast<size_t>(num_frame_sets_));
  Status status = ForEach([&](const FrameSet2D& frame_set) {
    frame_sets.push_back(frame_set);
    return Status::Ok();
  });
  if (!status.ok()) return status;
  return frame_sets;
}

}  // namespace mocap::acquisition
