// SPDX-License-Identifier: Apache-2.0
// Locating the data files shipped with the tool (marker-set templates and the like).
#pragma once

#include <string>
#include <string_view>

namespace mocap {

// Finds `relative` (e.g. "marker_sets/ballet72.toml") under the data folders, searched in
// order: the environment variable MOCAP_DATA_DIR, `<folder of the running executable>/../../data`
// (build/bin -> repository data/), and the source tree's data/ folder compiled in. Returns the
// path of the first existing regular file, or "" when none has it.
std::string FindDataFile(std::string_view relative);

}  // namespace mocap
