// SPDX-License-Identifier: Apache-2.0
// libFuzzer target over ParseC3d: any input must give a file or an error, never a crash, a hang
// or a read past the buffer (ASan/UBSan watch), and a successful parse must be self-consistent.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>

#include "core/c3d_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> bytes(data, size);
  // Both analog modes (reading and skipping), and both policies for data shorter than the
  // frame count (salvage the complete frames; refuse).
  for (const bool read_analog : {true, false}) {
    mocap::C3dReadOptions options;
    options.read_analog = read_analog;
    options.allow_short_data = read_analog;
    const mocap::StatusOr<mocap::C3dFile> file = mocap::ParseC3d(bytes, "fuzz.c3d", options);
    if (!file.ok()) {
      // Every error names the byte it is about.
      if (file.message().find("byte") == std::string::npos) std::abort();
      continue;
    }
    const mocap::MarkerTake& take = file->points;
    const uint64_t expected = static_cast<uint64_t>(take.num_frames) * take.labels.size();
    if (take.samples.size() != expected) std::abort();
    if (!take.descriptions.empty() && take.descriptions.size() != take.labels.size()) std::abort();
    for (const mocap::MarkerTake::Sample& s : take.samples) {
      if (s.valid() && !s.position_mm.allFinite()) std::abort();
    }
    const size_t channels = file->analog_labels.size();
    if (read_analog && channels > 0 &&
        file->analog.size() != static_cast<size_t>(take.num_frames) * channels *
                                   static_cast<size_t>(file->analog_samples_per_frame)) {
      std::abort();
    }
  }
  return 0;
}
