// SPDX-License-Identifier: Apache-2.0
// The BVH of `mocap solve` imported by an animation tool's importer: three.js's BVHLoader (the
// importer of three.js-based animation tools, run by Node.js from tests/bvh_import) must see the
// template's hierarchy and put every joint, frame by frame, where the simulator's truth has it,
// in the file's Y-up centimetres; with every channel order, with the seed's angles, and with the
// hips animated. Skipped, saying why, where Node.js or three.js is not installed
// (scripts/setup.sh runs `npm ci` in tests/bvh_import when npm is there).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "common/temp_dir.h"
#include "core/bvh.h"
#include "core/skeleton_template.h"
#include "core/trc.h"

namespace mocap::apps {
namespace {

using ::mocap::test::TempDir;

const std::string kImportDir = std::string(MOCAP_SOURCE_DIR) + "/tests/bvh_import";

// Why the importer cannot run here, or empty.
std::string ImporterMissing() {
  if (std::system("node --version > /dev/null 2>&1") != 0) return "Node.js is not installed";
  if (!std::filesystem::exists(kImportDir + "/node_modules/three/package.json")) {
    return "three.js is not installed (npm ci --prefix tests/bvh_import)";
  }
  return "";
}

// Joints and per-frame world positions as three.js sees them.
struct Imported {
  std::vector<std::string> names;
  std::vector<int> parents;
  std::vector<std::vector<Eigen::Vector3d>> positions;  // [frame][joint], file units and axes.
  double frame_time_s = 0;
};

bool Import(const std::string& bvh, const std::string& json_path, Imported* out) {
  const std::string command =
      "node '" + kImportDir + "/bvh_world_positions.mjs' '" + bvh + "' > '" + json_path + "'";
  if (std::system(command.c_str()) != 0) {
    ADD_FAILURE() << "three.js import failed: " << command;
    return false;
  }
  std::ifstream in(json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const auto& joint : j["joints"]) {
    out->names.push_back(joint["name"].get<std::string>());
    out->parents.push_back(joint["parent"].get<int>());
  }
  for (const auto& frame : j["positions"]) {
    std::vector<Eigen::Vector3d> joints;
    for (const auto& p : frame) joints.emplace_back(p[0], p[1], p[2]);
    out->positions.push_back(std::move(joints));
  }
  out->frame_time_s = j["frame_time"].get<double>();
  return true;
}

// Our Z-up millimetres in the file's Y-up centimetres (core/bvh.h: (x, y, z) -> (x, z, -y)).
Eigen::Vector3d ToFile(const Eigen::Vector3d& world_mm) {
  return Eigen::Vector3d(world_mm.x(), world_mm.z(), -world_mm.y()) / 10.0;
}

int IndexOf(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

// Our own reading of the file (ReadBvh and its FK), in the file's units and axes.
std::vector<std::vector<Eigen::Vector3d>> OurReading(const std::string& path) {
  StatusOr<BvhFile> bvh = ReadBvh(path);
  EXPECT_TRUE(bvh.ok()) << bvh.message();
  std::vector<std::vector<Eigen::Vector3d>> out;
  if (!bvh.ok()) return out;
  for (const BvhPose& pose : bvh->motion.frames) {
    std::vector<Eigen::Vector3d> position;
    BvhForwardKinematics(bvh->joints, pose, &position);
    // ReadBvh gives our Z-up millimetres; back to the file's frame for the comparison.
    for (Eigen::Vector3d& p : position) p = ToFile(p);
    out.push_back(std::move(position));
  }
  return out;
}

// Per-joint distance (cm) of the imported joints from the simulator's joint centres, as measured
// (the test output) on the honest default (markers on skin, 0.3 mm noise, 2 s of
// grand_battement): the seed's solver without and with animated hips, and the least-squares fit.
// In the ideal world (markers on bone) the seed's solver is measured too, for the comparison
// docs/skeleton.md states. The limits of the solve itself (tests/apps/solve_command_test.cc
// explains them): ankles and pelvis from markers, the hips where the simulator shifts them, the
// wrists where the fixed arm bones reach; the fit spreads each misfit over every joint.
using JointFigures = std::map<std::string, double>;
const JointFigures kSeedCm = {{"pelvis", 0.093},  {"l_foot", 0.588},  {"r_foot", 0.236},
                              {"l_thigh", 0.656}, {"r_thigh", 0.124}, {"l_hand", 0.516},
                              {"r_hand", 0.540},  {"head", 0.490}};
// With animated hips (measured): the kicking leg's hip comes nearer the true hip, its ankle
// farther from the true ankle.
const JointFigures kSeedAnimatedHipsCm = [] {
  JointFigures f = kSeedCm;
  f["l_foot"] = 0.786;
  f["l_thigh"] = 0.521;
  return f;
}();
const JointFigures kOptimizeCm = {{"pelvis", 0.385},  {"l_foot", 0.417},  {"r_foot", 0.120},
                                  {"l_thigh", 0.441}, {"r_thigh", 0.308}, {"l_hand", 0.096},
                                  {"r_hand", 0.080},  {"head", 0.137}};
const JointFigures kSeedIdealCm = {{"pelvis", 0.093},  {"l_foot", 0.262},  {"r_foot", 0.081},
                                   {"l_thigh", 0.657}, {"r_thigh", 0.124}, {"l_hand", 0.524},
                                   {"r_hand", 0.552},  {"head", 0.497}};

TEST(BvhImport, ThreeJsSeesTheHierarchyAndTheTrueMotion) {
  if (const std::string missing = ImporterMissing(); !missing.empty()) GTEST_SKIP() << missing;
  TempDir dir;
  // The take of the honest default and of the ideal world.
  SimExportOptions exported[2];
  for (const bool ideal : {false, true}) {
    SimExportOptions& e = exported[ideal ? 1 : 0];
    const std::string world = ideal ? "_ideal" : "";
    e.motion = "grand_battement";
    e.seconds = 2.0;
    e.noise_mm = 0.3;
    e.seed = 2;
    e.ideal = ideal;
    e.quiet = true;
    e.out_path = dir.File("take" + world + ".c3d");
    e.static_path = dir.File("static" + world + ".c3d");
    e.truth_trc_path = dir.File("joints" + world + ".trc");
    ASSERT_EQ(RunSimExport(e), 0);
  }
  StatusOr<SkeletonTemplate> ballet = LoadBuiltinSkeletonTemplate("ballet72");
  ASSERT_TRUE(ballet.ok());

  struct Case {
    const char* solver;
    const char* euler;
    bool animate_hips;
    bool ideal;
    const JointFigures* measured_cm;
  };
  for (const Case& c : {Case{"seed", "ZXY", false, false, &kSeedCm},
                        Case{"optimize", "ZXY", false, false, &kOptimizeCm},
                        Case{"seed", "YZX", true, false, &kSeedAnimatedHipsCm},
                        Case{"seed", "seed", false, false, &kSeedCm},
                        Case{"seed", "ZXY", false, true, &kSeedIdealCm}}) {
    const std::string what = std::string(c.solver) + ", " + c.euler +
                             (c.animate_hips ? ", hips animated" : "") +
                             (c.ideal ? ", ideal world" : ", honest default");
    SCOPED_TRACE(what);
    const SimExportOptions& take = exported[c.ideal ? 1 : 0];
    StatusOr<MarkerTake> truth = ReadTrc(take.truth_trc_path);
    ASSERT_TRUE(truth.ok()) << truth.message();
    SolveOptions solve;
    solve.in_path = take.out_path;
    solve.static_path = take.static_path;
    solve.out_path = dir.File("dance.bvh");
    solve.solver = c.solver;
    solve.euler = c.euler;
    solve.animate_hips = c.animate_hips;
    solve.quiet = true;
    ASSERT_EQ(RunSolve(solve), 0);
    Imported imported;
    ASSERT_TRUE(Import(solve.out_path, dir.File("imported.json"), &imported));

    // The hierarchy: the template's segments and parents.
    ASSERT_EQ(imported.names.size(), ballet->segments().size());
    for (size_t j = 0; j < imported.names.size(); ++j) {
      EXPECT_EQ(imported.names[j], ballet->segments()[j].name);
      EXPECT_EQ(imported.parents[j], ballet->segments()[j].parent_index) << imported.names[j];
    }
    ASSERT_EQ(static_cast<int64_t>(imported.positions.size()), truth->num_frames);
    EXPECT_NEAR(imported.frame_time_s, 1.0 / 120.0, 1e-12);

    // The importer reads the file as we do (to its float precision): the same joints in every
    // frame, so orders, signs, units, axes and the position channels mean the same to both.
    const std::vector<std::vector<Eigen::Vector3d>> ours = OurReading(solve.out_path);
    ASSERT_EQ(ours.size(), imported.positions.size());
    double disagreement_cm = 0;
    for (size_t f = 0; f < ours.size(); ++f) {
      for (size_t j = 0; j < ours[f].size(); ++j) {
        disagreement_cm = std::max(disagreement_cm, (ours[f][j] - imported.positions[f][j]).norm());
      }
    }
    EXPECT_LT(disagreement_cm, 1e-3);  // 0.01 mm.

    // And it sees the true motion: every joint within 25 % of what was measured, in centimetres.
    for (const auto& [name, measured] : *c.measured_cm) {
      const int j = IndexOf(imported.names, name);
      const int t = IndexOf(truth->labels, name);
      ASSERT_GE(j, 0) << name;
      ASSERT_GE(t, 0) << name;
      double worst = 0;
      for (size_t f = 0; f < imported.positions.size(); ++f) {
        worst = std::max(worst,
                         (imported.positions[f][static_cast<size_t>(j)] -
                          ToFile(truth->at(static_cast<int64_t>(f), t).position_mm.cast<double>()))
                             .norm());
      }
      EXPECT_LT(worst, 1.25 * measured) << name;
      std::printf("three.js import (%s): %-8s within %.3f cm of the true joint centre\n",
                  what.c_str(), name.c_str(), worst);
    }
    std::printf("%s: three.js and ReadBvh agree to %.2g cm\n", what.c_str(), disagreement_cm);
  }
}

}  // namespace
}  // namespace mocap::apps
