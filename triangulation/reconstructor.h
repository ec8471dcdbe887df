// SPDX-License-Identifier: Apache-2.0
// Reconstructor: turns a frame set of 2D centroids into 3D points with a given calibration:
// undistortion, correspondence across cameras by the epipolar constraint, support from the
// other cameras, greedy assignment (each centroid used once), multi-view triangulation with
// non-linear refinement, per-ray outlier rejection and ghost rejection.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/status.h"
#include "core/types.h"
#include "triangulation/triangulate.h"

namespace mocap::triangulation {

struct ReconstructorOptions {
  // Largest distance (px) of a centroid from the epipolar line of its partner to form a pair.
  double epipolar_gate_px = 2.0;
  // Largest reprojection distance (px) for a third camera's centroid to support a point.
  double support_gate_px = 2.0;
  // After refinement, rays whose reprojection error exceeds this are dropped one by one
  // (largest first) and the point is refined again; a point left with fewer than
  // min_cameras rays is rejected.
  // 0.5 px is over ten times the centroid noise of a well-lit marker, and well above the
  // reprojection RMS of a good calibration; a merged or partly hidden blob is off by more.
  double max_ray_error_px = 0.5;
  int min_cameras = 2;
  // Two markers' centres are never closer than a marker diameter (14.5 mm); a point this close
  // to one already accepted (with more rays) is a ghost made of leftover centroids.
  double min_point_separation_mm = 10.0;
  // A point seen by exactly two cameras is accepted only when the rays meet at least at this
  // angle and the pair is unambiguous: no other free centroid lies within
  // two_ray_ambiguity_px (more than the partner's own distance) of either epipolar line.
  // Otherwise two-ray matches are where ghosts come from.
  double min_two_ray_angle_deg = 5.0;
  double two_ray_ambiguity_px = 0.3;
  // A two-ray candidate within this distance of a predicted marker position (from the
  // tracker, see Reconstruct) continues that trajectory and skips the ambiguity and
  // contradiction tests below.
  double prediction_gate_mm = 10.0;
  // A two-ray point is also rejected when, of the other cameras that have it in view, more
  // than this fraction show no centroid near it (and at least three do: on a small rig the
  // one or two other cameras are often simply blocked by the body). Leftover centroids and
  // stray reflections pair up into two-ray ghosts that every other camera contradicts, while
  // a real marker seen by two cameras is usually explained elsewhere (out of view, or a merged
  // blob in a camera where it touches another marker).
  double max_two_ray_miss_fraction = 0.8;
  // Points outside this box (world, mm) are rejected (the capture volume plus a margin).
  Eigen::AlignedBox3d volume_world_mm{Eigen::Vector3d(-5000, -5000, -300),
                                      Eigen::Vector3d(5000, 5000, 3500)};
  RefineOptions refine;

  Status Check() const;
};

struct ReconstructorStats {
  int64_t frame_sets = 0;
  int64_t candidates = 0;
  int64_t points = 0;
  int64_t rejected_two_ray_ambiguous = 0;
  int64_t rejected_residual = 0;
  int64_t rejected_too_close = 0;
  int64_t dropped_rays = 0;
};

class Reconstructor {
 public:
  // `cameras[i]` is camera i of the frame sets (the same order as calibration.toml); at most
  // kMaxCameras (64) are used.
  Reconstructor(std::vector<CameraModel> cameras, const ReconstructorOptions& options);

  // Reconstructs one frame set into `out` (cleared first). `predicted_world_mm` (optional) are
  // where tracked markers are expected in this frame set: two-ray points that continue one
  // of them are accepted even where the epipolar geometry alone is ambiguous, as on small
  // rigs, where many markers are seen by just two cameras. Internal buffers are reused, so
  // after the first few frame sets this does not allocate. Not thread-safe; use one
  // Reconstructor per thread.
  void Reconstruct(const FrameSet2D& frame_set, FrameSet3D* out,
                   std::span<const Eigen::Vector3d> predicted_world_mm = {});

  const ReconstructorStats& stats() const { return stats_; }
  const std::vector<CameraModel>& cameras() const { return cameras_; }

 private:
  struct CentroidRef {
    int camera = 0;
    int index = 0;  // Into the camera's centroid list.
  };
  struct Candidate {
    double score = 0.0;  // Higher is better.
    int first_obs = 0;   // Into candidate_obs_.
    int num_obs = 0;
    double rms_px = 0.0;
    double prediction_distance_mm = 0.0;  // Two-ray candidates: to the nearest prediction.
    Eigen::Vector3d point_world_mm = Eigen::Vector3d::Zero();
  };
  struct CameraData {
    bool present = false;
    std::vector<Eigen::Vector2d> pixels;
    std::vector<Eigen::Vector3d> normalized;  // (x, y, 1) undistorted; z = 0 if it failed.
    std::vector<Eigen::Vector3d> rays_world;  // Unit directions.
    std::vector<uint8_t> used;
    // Uniform grid over the image for nearest-centroid queries.
    std::vector<int> cell_start;  // Size cells + 1.
    std::vector<int> cell_items;
  };

  void PrepareCamera(int c, const CameraCentroids& centroids);
  // Nearest centroid within gate_px, or -1; with rays_only, only centroids that give a ray.
  int FindNearest(int camera, const Eigen::Vector2d& pixel, double gate_px, bool rays_only) const;
  bool ContradictedByOtherCameras(const Eigen::Vector3d& x, uint64_t seen_mask) const;
  // True when no other free centroid of cam_b lies within two_ray_ambiguity_px (beyond
  // idx_b's own distance) of the epipolar line of centroid idx_a of cam_a.
  bool IsUnambiguousPartner(int cam_a, int idx_a, int cam_b, int idx_b) const;
  bool EvaluateCandidate(Candidate* candidate);
  void GenerateCandidates();
  void AcceptCandidates(FrameSet3D* out);
  bool TooCloseToAccepted(const Eigen::Vector3d& x, const FrameSet3D& out) const;
  bool FinishPoint(std::vector<Observation>* observations, const Eigen::Vector3d& initial,
                   Point3D* point);

  std::vector<CameraModel> cameras_;
  ReconstructorOptions options_;
  std::span<const Eigen::Vector3d> predicted_;  // Borrowed for one Reconstruct() call.
  std::vector<Eigen::Matrix3d> essential_;      // essential_[a * n + b]: x_b^T E x_a = 0.
  std::vector<CameraData> data_;
  int grid_cell_px_ = 32;
  std::vector<int> grid_cols_, grid_rows_;
  std::vector<Candidate> candidates_;
  std::vector<CentroidRef> candidate_obs_;
  std::vector<int> heap_;
  std::vector<Observation> scratch_obs_;
  std::vector<Ray> scratch_rays_;
  std::vector<CentroidRef> scratch_refs_;
  ReconstructorStats stats_;
};

}  // namespace mocap::triangulation
