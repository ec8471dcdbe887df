// SPDX-License-Identifier: Apache-2.0
// FindDataFile: the data-folder search order (environment, next to the executable, source tree).
#include "core/data_path.h"

#include <cstdlib>
#include <filesystem>
#include <system_error>

namespace mocap {
namespace {

bool IsRegularFile(const std::filesystem::path& path) {
  std::error_code error;
  return std::filesystem::is_regular_file(path, error);
}

}  // namespace

std::string FindDataFile(std::string_view relative) {
  namespace fs = std::filesystem;
  if (relative.empty()) return "";
  const fs::path relative_path{std::string(relative)};

  if (const char* env = std::getenv("MOCAP_DATA_DIR"); env != nullptr && env[0] != '\0') {
    const fs::path candidate = fs::path(env) / relative_path;
    if (IsRegularFile(candidate)) return candidate.string();
  }

  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) {
    // build/bin/<exe> -> <repo>/data.
    const fs::path candidate = exe.parent_path() / ".." / ".." / "data" / relative_path;
    if (IsRegularFile(candidate)) return candidate.lexically_normal().string();
  }

#ifdef MOCAP_SOURCE_DATA_DIR
  {
    const fs::path candidate = fs::path(MOCAP_SOURCE_DATA_DIR) / relative_path;
    if (IsRegularFile(candidate)) return candidate.string();
  }
#endif
  return "";
}

}  // namespace mocap
