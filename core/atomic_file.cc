// SPDX-License-Identifier: Apache-2.0
// Crash-safe file replacement (write a temporary, fsync, rename).
#include "core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace mocap {
namespace {

std::string ParentFolder(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

}  // namespace

StatusOr<AtomicFile> AtomicFile::Create(const std::string& path) {
  const std::string tmp_path = path + ".tmp";
  const int fd = ::open(tmp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::Error("cannot write " + path + ": " + std::strerror(errno));
  return AtomicFile(path, fd);
}

AtomicFile::AtomicFile(AtomicFile&& other) noexcept
    : path_(std::move(other.path_)), fd_(std::exchange(other.fd_, -1)) {}

AtomicFile& AtomicFile::operator=(AtomicFile&& other) noexcept {
  if (this != &other) {
    Abandon();
    path_ = std::move(other.path_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

AtomicFile::~AtomicFile() { Abandon(); }

void AtomicFile::Abandon() {
  if (fd_ < 0) return;
  ::close(fd_);
  fd_ = -1;
  ::unlink((path_ + ".tmp").c_str());
}

Status AtomicFile::Fail(const std::string& what) {
  const std::string message = "cannot write " + path_ + ": " + what + ": " + std::strerror(errno);
  Abandon();
  return Status::Error(message);
}

Status AtomicFile::Write(std::string_view bytes) {
  if (fd_ < 0) return Status::Error("cannot write " + path_ + ": file already closed");
  const char* data = bytes.data();
  size_t remaining = bytes.size();
  while (remaining > 0) {
    const ssize_t n = ::write(fd_, data, remaining);
    if (n < 0) {
      if (errno == EINTR) continue;
      return Fail("write failed");
    }
    data += n;
    remaining -= static_cast<size_t>(n);
  }
  return Status::Ok();
}

Status AtomicFile::WriteWhenFull(std::string* buffer) {
  if (buffer->size() < kChunkBytes) return Status::Ok();
  if (Status s = Write(*buffer); !s.ok()) return s;
  buffer->clear();
  return Status::Ok();
}

Status AtomicFile::FinishAndCommit(std::string_view rest) {
  if (Status s = Write(rest); !s.ok()) return s;
  return Commit();
}

Status AtomicFile::Commit() {
  if (fd_ < 0) return Status::Error("cannot write " + path_ + ": file already closed");
  if (::fsync(fd_) != 0) return Fail("fsync failed");
  // close() can report a deferred write error, so it is checked before the rename.
  const int fd = std::exchange(fd_, -1);
  const std::string tmp_path = path_ + ".tmp";
  if (::close(fd) != 0 || ::rename(tmp_path.c_str(), path_.c_str()) != 0) {
    const std::string message =
        "cannot write " + path_ + ": close/rename failed: " + std::strerror(errno);
    ::unlink(tmp_path.c_str());
    return Status::Error(message);
  }
  // Make the rename durable too; a failure here does not undo a complete file.
  const int dir_fd = ::open(ParentFolder(path_).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  StatusOr<AtomicFile> file = AtomicFile::Create(path);
  if (!file.ok()) return file.status();
  if (Status s = file->Write(contents); !s.ok()) return s;
  return file->Commit();
}

}  // namespace mocap
