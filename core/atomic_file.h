// SPDX-License-Identifier: Apache-2.0
// AtomicFile: replace a file so that readers see either the old or the complete new content.
#pragma once

#include <string>
#include <string_view>
#include <utility>

#include "core/status.h"

namespace mocap {

// Writes to PATH.tmp; Commit() fsyncs it, renames it over PATH and fsyncs the folder, so a
// crash never leaves a half-written file at PATH. Destroying an uncommitted AtomicFile removes
// the temporary. Every error names the path and the system error.
class AtomicFile {
 public:
  static StatusOr<AtomicFile> Create(const std::string& path);

  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();

  Status Write(std::string_view bytes);
  Status Commit();

  // For a file built up in a buffer (the text exporters): once `buffer` holds kChunkBytes it is
  // written and cleared, so a long take needs neither the whole file in memory nor a write per
  // line. Call after each line; FinishAndCommit writes the rest and commits.
  static constexpr size_t kChunkBytes = 1 << 20;
  Status WriteWhenFull(std::string* buffer);
  Status FinishAndCommit(std::string_view rest);

 private:
  AtomicFile(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  void Abandon();
  Status Fail(const std::string& what);

  std::string path_;
  int fd_ = -1;
};

// One-shot form: the whole content at once.
Status WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace mocap
