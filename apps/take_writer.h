// SPDX-License-Identifier: Apache-2.0
// Writing a reconstructed take's exports (C3D now; TRC and BVH with later issues).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap::apps {

// Writes the unlabeled trajectories as C3D. When there are more trajectories than C3D's
// POINT:LABELS holds (255), trajectories that never overlap in time share a slot.
Status WriteTrajectoriesC3d(const std::string& path, const std::vector<Trajectory>& trajectories,
                            int64_t num_frames, double rate_hz);

}  // namespace mocap::apps
