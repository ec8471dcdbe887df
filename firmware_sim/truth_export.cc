// SPDX-License-Identifier: Apache-2.0
// Truth export of a simulated take: labeled markers with noise and gaps, joint centres, segment
// poses and their CSV form.
#include "firmware_sim/truth_export.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <utility>

#include "core/atomic_file.h"
#include "core/number_text.h"
#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr uint64_t kNoiseStream = 0x4e4f495345ull;  // "NOISE"
constexpr uint64_t kGapStream = 0x474150ull;        // "GAP"
// Placement attempts per random gap before giving up: with the take's markers and frames
// mostly free this is never reached; it bounds the work when the request cannot fit.
constexpr int kGapPlacementAttempts = 1000;
constexpr double kRadToDeg = 57.29577951308232;

std::string Number(double value) {
  std::string s;
  AppendShortestDouble(s, value);
  return s;
}

// Time of a sample row in seconds: SimWorld's exposure time of frame k.
double TimeOfFrameS(const SimWorld& world, int64_t k) {
  return static_cast<double>(world.ExposureTimeNs(k)) * 1e-9;
}

// An integer in [0, n) from a uniform draw.
int64_t UniformIndex(SplitMix64& rng, int64_t n) {
  return std::min(n - 1, static_cast<int64_t>(rng.Uniform() * static_cast<double>(n)));
}

// True when [start, start + length) on a marker leaves at least one valid frame between it and
// every gap already cut there (touching gaps would merge into one).
bool FitsBetween(const std::vector<TruthGap>& cut, int64_t start, int64_t length) {
  for (const TruthGap& g : cut) {
    if (start + length >= g.first_frame && start <= g.first_frame + g.num_frames) return false;
  }
  return true;
}

Status CutRandomGaps(const TruthExportOptions& options, MarkerTake* take,
                     std::vector<TruthGap>* gaps_out) {
  const int64_t frames = take->num_frames;
  const int markers = take->num_points();
  const int64_t shortest =
      std::max<int64_t>(1, std::llround(options.gap_min_seconds * take->rate_hz));
  const int64_t longest =
      std::max<int64_t>(shortest, std::llround(options.gap_max_seconds * take->rate_hz));
  if (options.gap_count == 0) return Status::Ok();
  if (markers == 0)
    return Status::Error("truth export: random gaps asked of a take with no markers");
  // A valid frame before and after every gap.
  if (shortest + 2 > frames) {
    return Status::Error("truth export: random gaps of at least " + std::to_string(shortest) +
                         " frames need a take of at least " + std::to_string(shortest + 2) +
                         " frames, the take has " + std::to_string(frames));
  }
  std::vector<std::vector<TruthGap>> per_marker(static_cast<size_t>(markers));
  SplitMix64 rng(HashKeys({options.seed, kGapStream}));
  for (int g = 0; g < options.gap_count; ++g) {
    bool placed = false;
    for (int attempt = 0; attempt < kGapPlacementAttempts && !placed; ++attempt) {
      const int marker = static_cast<int>(UniformIndex(rng, markers));
      const int64_t length = shortest + UniformIndex(rng, longest - shortest + 1);
      if (length + 2 > frames) continue;
      // Start in [1, frames - 1 - length]: frames 0 and frames - 1 stay valid.
      const int64_t start = 1 + UniformIndex(rng, frames - 1 - length);
      std::vector<TruthGap>& cut = per_marker[static_cast<size_t>(marker)];
      if (!FitsBetween(cut, start, length)) continue;
      cut.push_back({marker, start, length});
      placed = true;
    }
    if (!placed) {
      return Status::Error("truth export: could not place random gap " + std::to_string(g + 1) +
                           " of " + std::to_string(options.gap_count) + " (" +
                           std::to_string(shortest) + ".." + std::to_string(longest) +
                           " frames) apart from the others in " + std::to_string(frames) +
                           " frames of " + std::to_string(markers) +
                           " markers; ask for fewer or shorter gaps or a longer take");
    }
  }
  if (gaps_out != nullptr) gaps_out->clear();
  for (std::vector<TruthGap>& cut : per_marker) {
    std::sort(cut.begin(), cut.end(),
              [](const TruthGap& a, const TruthGap& b) { return a.first_frame < b.first_frame; });
    for (const TruthGap& g : cut) {
      for (int64_t f = g.first_frame; f < g.first_frame + g.num_frames; ++f) {
        take->at(f, g.marker) = MarkerTake::Sample{};
      }
      if (gaps_out != nullptr) gaps_out->push_back(g);
    }
  }
  return Status::Ok();
}

// The body part of the truth is there: not a floor frame and not an empty volume.
Status CheckHasBody(const SimWorld& world) {
  if (world.options().empty_volume) {
    return Status::Error("truth export: the world is an empty volume (nobody in it)");
  }
  if (world.options().scene == kSceneFloorFrame) {
    return Status::Error("truth export: the floor_frame scene has no body (no joints)");
  }
  return Status::Ok();
}

Eigen::Quaterniond PositiveW(const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond n = q.normalized();
  return n.w() < 0 ? Eigen::Quaterniond(-n.w(), -n.x(), -n.y(), -n.z()) : n;
}

}  // namespace

std::string_view TruthGapModeName(TruthGapMode mode) {
  switch (mode) {
    case TruthGapMode::kNone:
      return "none";
    case TruthGapMode::kOcclusion:
      return "occlusion";
    case TruthGapMode::kRandom:
      return "random";
  }
  return "none";
}

StatusOr<TruthGapMode> ParseTruthGapMode(std::string_view name) {
  for (TruthGapMode mode : {TruthGapMode::kNone, TruthGapMode::kOcclusion, TruthGapMode::kRandom}) {
    if (name == TruthGapModeName(mode)) return mode;
  }
  return Status::Error("unknown gap mode '" + std::string(name) +
                       "' (known: none, occlusion, random)");
}

Status TruthExportOptions::Check() const {
  if (!std::isfinite(noise_mm) || noise_mm < 0.0 || noise_mm > 1000.0) {
    return Status::Error("TruthExportOptions.noise_mm must be in [0, 1000] mm, got " +
                         Number(noise_mm));
  }
  if (min_cameras < 1 || min_cameras > kMaxCameras) {
    return Status::Error("TruthExportOptions.min_cameras must be in 1.." +
                         std::to_string(kMaxCameras) + ", got " + std::to_string(min_cameras));
  }
  if (gap_count < 0) {
    return Status::Error("TruthExportOptions.gap_count must be >= 0, got " +
                         std::to_string(gap_count));
  }
  if (!std::isfinite(gap_min_seconds) || !(gap_min_seconds > 0.0)) {
    return Status::Error("TruthExportOptions.gap_min_seconds must be a positive number, got " +
                         Number(gap_min_seconds));
  }
  if (!std::isfinite(gap_max_seconds) || gap_max_seconds < gap_min_seconds) {
    return Status::Error("TruthExportOptions.gap_max_seconds must be >= gap_min_seconds (" +
                         Number(gap_min_seconds) + "), got " + Number(gap_max_seconds));
  }
  return Status::Ok();
}

StatusOr<MarkerTake> ExportMarkers(const SimWorld& world, const TruthExportOptions& options,
                                   std::vector<TruthGap>* gaps) {
  if (gaps != nullptr) gaps->clear();
  if (Status s = options.Check(); !s.ok()) return s;
  if (world.options().empty_volume) {
    return Status::Error("truth export: the world is an empty volume (no markers)");
  }
  const MarkerSet& set = world.marker_set();
  MarkerTake take;
  take.rate_hz = world.fps();
  take.first_frame = 1;
  for (const MarkerTemplate& m : set.markers) {
    take.labels.push_back(m.name);
    take.descriptions.push_back(m.description);
  }
  take.Resize(world.num_frames());

  const size_t num_markers = set.markers.size();
  const bool occlusion = options.gaps == TruthGapMode::kOcclusion;
  const float residual_mm = static_cast<float>(options.noise_mm);
  // Reused across frames: the loop allocates nothing once these are sized.
  PerformerState state;
  std::vector<MarkerView> views;
  std::vector<uint64_t> seen_by(num_markers);
  for (int64_t k = 0; k < take.num_frames; ++k) {
    world.FillStateAt(TimeOfFrameS(world, k), &state);
    std::fill(seen_by.begin(), seen_by.end(), uint64_t{0});
    for (int c = 0; c < world.num_cameras(); ++c) {
      world.Truth(c, k, &views);
      for (size_t m = 0; m < num_markers && m < views.size(); ++m) {
        if (views[m].visible) seen_by[m] |= uint64_t{1} << c;
      }
    }
    for (size_t m = 0; m < num_markers; ++m) {
      if (occlusion && std::popcount(seen_by[m]) < options.min_cameras) continue;
      Eigen::Vector3d p = state.markers_world_mm[m];
      if (options.noise_mm > 0.0) {
        for (int axis = 0; axis < 3; ++axis) {
          // Counter-based draws: the noise of a sample does not depend on gaps or frame order.
          p[axis] +=
              options.noise_mm *
              NormalFromHash(HashKeys({options.seed, kNoiseStream, static_cast<uint64_t>(m),
                                       static_cast<uint64_t>(k), static_cast<uint64_t>(axis)}));
        }
      }
      take.at(k, static_cast<int>(m)) = {p.cast<float>(), residual_mm, seen_by[m]};
    }
  }
  if (options.gaps == TruthGapMode::kRandom) {
    if (Status s = CutRandomGaps(options, &take, gaps); !s.ok()) return s;
  }
  return take;
}

StatusOr<MarkerTake> ExportJointCenters(const SimWorld& world) {
  if (Status s = CheckHasBody(world); !s.ok()) return s;
  MarkerTake take;
  take.rate_hz = world.fps();
  take.first_frame = 1;
  const auto& segments = world.body().segments();
  for (int p = 0; p < world.num_performers(); ++p) {
    const std::string prefix = PerformerPrefix(p);
    for (const std::string_view name : kBodySegmentNames) {
      take.labels.push_back(prefix + std::string(name));
      const int index = BodySegmentIndex(name);
      const int parent = index >= 0 ? segments[static_cast<size_t>(index)].parent : -1;
      take.descriptions.push_back(parent < 0 ? prefix + "pelvis centre (true)"
                                             : prefix + std::string(name) +
                                                   " joint centre (true), child of " + prefix +
                                                   segments[static_cast<size_t>(parent)].name);
    }
  }
  take.Resize(world.num_frames());
  PerformerState state;
  for (int64_t k = 0; k < take.num_frames; ++k) {
    world.FillStateAt(TimeOfFrameS(world, k), &state);
    if (state.joint_centers_world_mm.size() != take.labels.size()) {
      return Status::Error("truth export: the world's state has " +
                           std::to_string(state.joint_centers_world_mm.size()) +
                           " joint centres for " + std::to_string(take.labels.size()) + " labels");
    }
    for (size_t s = 0; s < take.labels.size(); ++s) {
      take.at(k, static_cast<int>(s)) = {state.joint_centers_world_mm[s].cast<float>(), 0.0f, 0};
    }
  }
  return take;
}

Status SegmentPoseTake::Check() const {
  if (!std::isfinite(rate_hz) || !(rate_hz > 0)) {
    return Status::Error("SegmentPoseTake.rate_hz must be a positive number, got " +
                         Number(rate_hz));
  }
  if (first_frame < 1) {
    return Status::Error("SegmentPoseTake.first_frame must be >= 1, got " +
                         std::to_string(first_frame));
  }
  if (num_frames < 0) {
    return Status::Error("SegmentPoseTake.num_frames must be >= 0, got " +
                         std::to_string(num_frames));
  }
  if (parents.size() != segments.size()) {
    return Status::Error("SegmentPoseTake.parents has " + std::to_string(parents.size()) +
                         " entries for " + std::to_string(segments.size()) + " segments");
  }
  for (size_t i = 0; i < parents.size(); ++i) {
    if (parents[i] < -1 || parents[i] >= num_segments()) {
      return Status::Error("SegmentPoseTake.parents[" + std::to_string(i) + "] (" + segments[i] +
                           ") = " + std::to_string(parents[i]) + " is not a segment index");
    }
  }
  const size_t expected = static_cast<size_t>(num_frames) * segments.size();
  if (world_from_segment.size() != expected || parent_from_segment.size() != expected) {
    return Status::Error("SegmentPoseTake: world_from_segment and parent_from_segment need " +
                         std::to_string(expected) + " entries (num_frames * segments), got " +
                         std::to_string(world_from_segment.size()) + " and " +
                         std::to_string(parent_from_segment.size()));
  }
  return Status::Ok();
}

StatusOr<SegmentPoseTake> ExportSegmentPoses(const SimWorld& world) {
  if (Status s = CheckHasBody(world); !s.ok()) return s;
  SegmentPoseTake poses;
  poses.rate_hz = world.fps();
  poses.first_frame = 1;
  poses.num_frames = world.num_frames();
  // Performer p's segment s at p * kNumSegments + s, as in PerformerState.
  for (int p = 0; p < world.num_performers(); ++p) {
    for (const SegmentSpec& spec : world.body().segments()) {
      poses.segments.push_back(PerformerPrefix(p) + spec.name);
      poses.parents.push_back(spec.parent < 0 ? -1 : p * kNumSegments + spec.parent);
    }
  }
  const size_t n = poses.segments.size();
  poses.world_from_segment.reserve(static_cast<size_t>(poses.num_frames) * n);
  poses.parent_from_segment.reserve(static_cast<size_t>(poses.num_frames) * n);
  PerformerState state;
  for (int64_t k = 0; k < poses.num_frames; ++k) {
    world.FillStateAt(TimeOfFrameS(world, k), &state);
    if (state.world_from_segment.size() != n || state.joint_local_rotations.size() != n) {
      return Status::Error("truth export: the world's state has " +
                           std::to_string(state.world_from_segment.size()) +
                           " segments, the body " + std::to_string(n));
    }
    poses.world_from_segment.insert(poses.world_from_segment.end(),
                                    state.world_from_segment.begin(),
                                    state.world_from_segment.end());
    poses.parent_from_segment.insert(poses.parent_from_segment.end(),
                                     state.joint_local_rotations.begin(),
                                     state.joint_local_rotations.end());
  }
  return poses;
}

Status WriteSegmentPosesCsv(const std::string& path, const SegmentPoseTake& poses) {
  if (Status s = poses.Check(); !s.ok()) return Status::Error(path + ": " + s.message());
  std::string out =
      "frame,time_s,segment,parent,world_qw,world_qx,world_qy,world_qz,world_x_mm,world_y_mm,"
      "world_z_mm,joint_qw,joint_qx,joint_qy,joint_qz,joint_rx_deg,joint_ry_deg,joint_rz_deg\n";
  out.reserve(out.size() + static_cast<size_t>(poses.num_frames) * poses.segments.size() * 200);
  auto field = [&out](double v) {
    out.push_back(',');
    AppendShortestDouble(out, v + 0.0);  // + 0.0 prints -0 as 0.
  };
  for (int64_t k = 0; k < poses.num_frames; ++k) {
    const int64_t frame = poses.first_frame + k;
    for (int s = 0; s < poses.num_segments(); ++s) {
      out.append(std::to_string(frame)).push_back(',');
      AppendFixed(out, static_cast<double>(frame - 1) / poses.rate_hz, 6);
      out.push_back(',');
      out.append(poses.segments[static_cast<size_t>(s)]).push_back(',');
      const int parent = poses.parents[static_cast<size_t>(s)];
      if (parent >= 0) out.append(poses.segments[static_cast<size_t>(parent)]);
      const Rigid3d& world_from_segment = poses.WorldFromSegment(k, s);
      const Eigen::Quaterniond world_q = PositiveW(world_from_segment.rotation);
      for (double v : {world_q.w(), world_q.x(), world_q.y(), world_q.z()}) field(v);
      for (int i = 0; i < 3; ++i) field(world_from_segment.translation[i]);
      const Eigen::Quaterniond joint_q = PositiveW(poses.ParentFromSegment(k, s));
      for (double v : {joint_q.w(), joint_q.x(), joint_q.y(), joint_q.z()}) field(v);
      const Eigen::Vector3d rotation_vector_deg = RotationVectorFromQuaternion(joint_q) * kRadToDeg;
      for (int i = 0; i < 3; ++i) field(rotation_vector_deg[i]);
      out.push_back('\n');
    }
  }
  return WriteFileAtomically(path, out);
}

SimWorldOptions StaticTrialWorldOptions(const SimWorldOptions& take, double seconds) {
  SimWorldOptions options = take;
  options.scene = kScenePerformer;
  options.motion = "static";
  options.empty_volume = false;
  options.seconds = seconds;
  return options;
}

}  // namespace mocap::sim
