// SPDX-License-Identifier: Apache-2.0
// The `mocap` sub-commands: each returns the process exit code and prints its own errors.
#pragma once

#include <cstdint>
#include <string>

namespace mocap::apps {

struct DemoOptions {
  std::string out_dir;  // Empty: ./takes/demo-<time>.
  int cameras = 8;
  double fps = 120.0;
  double seconds = 4.0;
  std::string motion = "grand_battement";
  uint64_t seed = 1;
  double drop_probability = 0.0;
  bool quiet = false;
};
int RunDemo(const DemoOptions& options);

struct ReconstructOptions {
  std::string images_dir;
  std::string calibration_path;
  double fps = 120.0;
  std::string out_path;
  int threshold = 40;
  bool quiet = false;
};
int RunReconstruct(const ReconstructOptions& options);

}  // namespace mocap::apps
