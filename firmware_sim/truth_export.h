// SPDX-License-Identifier: Apache-2.0
// Ground truth of a simulated take as data files: the labeled markers (with seeded noise and
// occlusion or random gaps), the true joint centres and the true segment poses and joint
// rotations, so every later stage (gap filling, skeleton solving) can be scored against truth.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/marker_take.h"
#include "core/rigid3d.h"
#include "core/status.h"
#include "firmware_sim/sim_world.h"

namespace mocap::sim {

// Where the exported markers are missing.
enum class TruthGapMode {
  kNone,       // Every marker in every frame.
  kOcclusion,  // As the cameras would lose them: where fewer than min_cameras see the marker.
  kRandom,     // gap_count gaps cut at seeded random markers and times.
};

// "none", "occlusion", "random".
std::string_view TruthGapModeName(TruthGapMode mode);
// The mode of a name as TruthGapModeName gives it; an error listing the names otherwise.
StatusOr<TruthGapMode> ParseTruthGapMode(std::string_view name);

struct TruthExportOptions {
  // Gaussian noise added to each coordinate of each marker sample (sigma, mm); 0: exact truth.
  double noise_mm = 0.0;
  TruthGapMode gaps = TruthGapMode::kNone;
  // kOcclusion: a sample is kept where at least this many cameras see the marker (two rays are
  // the least a triangulation needs).
  int min_cameras = 2;
  // kRandom: the number of gaps over the whole take (each on one marker), and the range of
  // their lengths (s). Lengths are whole frames drawn uniformly from
  // [round(gap_min_seconds * fps), round(gap_max_seconds * fps)] (at least 1 frame). Every gap
  // has a valid sample of its marker on both sides (a gap, not a marker that is absent at the
  // start or end of the take) and gaps on the same marker never touch, so the take holds exactly
  // gap_count gaps.
  int gap_count = 10;
  double gap_min_seconds = 0.1;
  double gap_max_seconds = 1.0;
  // Seeds the noise and the random gaps (independently of the world's seed).
  uint64_t seed = 1;

  Status Check() const;
};

// A gap cut by kRandom, in sample rows of the take (frame 0 = first row).
struct TruthGap {
  int marker = 0;
  int64_t first_frame = 0;
  int64_t num_frames = 0;
};

// The labeled marker take of `world` (labels and descriptions from world.marker_set(), one
// sample per frame k at the exposure time k / fps, first_frame 1, rate fps): the true marker
// centres (PerformerState::markers_world_mm) plus the requested noise, missing where the gap mode
// says. Each valid sample has residual_mm = noise_mm (the spread a real reconstruction would
// have) and camera_mask = the cameras that see the marker per SimWorld::Truth (bit c: camera c),
// which may be 0 outside kOcclusion. `gaps`, when not null, receives the gaps cut by kRandom
// (sorted by marker, then frame; empty for the other modes).
// Errors: options fail Check(); the world is an empty volume; random gaps that cannot be placed
// (a take too short for the lengths, or too many gaps for the markers).
StatusOr<MarkerTake> ExportMarkers(const SimWorld& world, const TruthExportOptions& options,
                                   std::vector<TruthGap>* gaps = nullptr);

// The true joint centre of every body segment per frame (labels kBodySegmentNames: each
// segment's proximal joint centre, the pelvis centre for the pelvis; PerformerState::
// joint_centers_world_mm) as a take at the world's rate. Samples are exact, residual 0 and
// camera mask 0 (computed, not measured). This is where the simulator's hip shift shows: in
// grand_battement the l_thigh / r_thigh centres move up to 6 mm in the pelvis frame.
// With two performers the second's follow the first's, prefixed PerformerPrefix(1).
// Errors: the scene has no body (floor frame, empty volume).
StatusOr<MarkerTake> ExportJointCenters(const SimWorld& world);

// The true pose of every body segment per frame, for comparing solved joint angles with truth.
struct SegmentPoseTake {
  double rate_hz = 0;
  int64_t first_frame = 1;  // Frame number of row 0, as in MarkerTake.
  int64_t num_frames = 0;
  std::vector<std::string> segments;  // kBodySegmentNames.
  std::vector<int> parents;           // Index into segments; -1 for the root (pelvis).
  // Frame-major, as MarkerTake: index frame * segments.size() + segment.
  std::vector<Rigid3d> world_from_segment;
  // The joint rotation parent_from_segment (the pelvis: world_from_pelvis), the quantity a
  // skeleton solver's Euler angles decompose.
  std::vector<Eigen::Quaterniond> parent_from_segment;

  int num_segments() const { return static_cast<int>(segments.size()); }
  const Rigid3d& WorldFromSegment(int64_t frame, int segment) const {
    return world_from_segment[static_cast<size_t>(frame) * segments.size() +
                              static_cast<size_t>(segment)];
  }
  const Eigen::Quaterniond& ParentFromSegment(int64_t frame, int segment) const {
    return parent_from_segment[static_cast<size_t>(frame) * segments.size() +
                               static_cast<size_t>(segment)];
  }
  // Sizes consistent; the message names the field.
  Status Check() const;
};

// The segment poses of `world` at every frame (with two performers, the second's segments
// follow the first's, prefixed and with their parents among them). Errors as
// ExportJointCenters.
StatusOr<SegmentPoseTake> ExportSegmentPoses(const SimWorld& world);

// Writes the poses as CSV (RFC 4180), one row per frame and segment:
//   frame,time_s,segment,parent,world_qw,world_qx,world_qy,world_qz,world_x_mm,world_y_mm,
//   world_z_mm,joint_qw,joint_qx,joint_qy,joint_qz,joint_rx_deg,joint_ry_deg,joint_rz_deg
// world_* is world_from_segment (unit quaternion, w >= 0, and the origin = the joint centre),
// joint_* is parent_from_segment as a unit quaternion (w >= 0) and as a rotation vector in
// degrees (axis * angle, a form free of any Euler order); `parent` is the parent's name, empty
// for the pelvis. Time is (frame - 1) / rate with 6 decimals, as TRC and CSV marker files;
// other numbers are printed with the fewest digits that read back to the same double. The file
// appears complete or not at all. Errors (the take fails Check(), the path cannot be written)
// name the path.
Status WriteSegmentPosesCsv(const std::string& path, const SegmentPoseTake& poses);

// The world options of the static trial that goes with a take of `take`: the same rig, seed,
// marker set and rate, the "static" clip (standing still, sway below 2 mm), `seconds` long.
SimWorldOptions StaticTrialWorldOptions(const SimWorldOptions& take, double seconds);

}  // namespace mocap::sim
