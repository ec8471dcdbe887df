// SPDX-License-Identifier: Apache-2.0
// Wand calibration: every camera's lens and pose from a wand waved through the volume, with no
// prior poses: pairwise essential matrices chained over the camera graph, metric scale from the
// wand, then one global bundle adjustment (Ceres) with the wand's geometry as a constraint.
#pragma once

#include <functional>
#include <span>
#include <string>
#include <vector>

#include "core/calibration_target.h"
#include "core/camera.h"
#include "core/status.h"
#include "triangulation/wand_detect.h"

namespace mocap::triangulation {

struct WandCalibrationOptions {
  // Sampling: at most this many wand frames go into the solve, chosen to spread the views
  // over each camera's image (coverage grid below) rather than taking them all.
  int max_frames = 2500;
  // Image coverage grid (columns x rows) of each camera, for sampling, quality and advice.
  int coverage_cols = 6;
  int coverage_rows = 4;
  // A camera with fewer wand views than this is solved if it can be but flagged with a
  // warning; with fewer than min_views_to_solve (counting views in frames that another camera
  // also sees) it is left out: a warning names it and its quality has solved = false.
  int min_views_warn = 300;
  int min_views_to_solve = 30;

  // Initial estimate: relative pose of each camera pair sharing at least min_pair_frames wand
  // frames, by the essential matrix (five-point, RANSAC) on points normalised with the nominal
  // lenses; chained over a maximum spanning tree of the camera graph (weights: inlier count).
  int min_pair_frames = 40;
  double ransac_threshold_px = 3.0;  // Nominal lenses are off, distortion is unknown.
  double ransac_confidence = 0.999;

  // Global bundle adjustment over intrinsics (fx and fy solved separately, cx, cy, k1, k2;
  // optionally p1 p2 and k3), camera poses and wand poses (a rigid wand: its marker distances
  // are exact by construction).
  // Tangential (p1 p2) and k3 are on by default: lenses such as the simulated rig's have them,
  // and leaving them out costs about 1 mm and 0.1 degree per camera (bench/calib_study).
  bool refine_principal_point = true;
  bool refine_tangential = true;
  bool refine_k3 = true;
  double robust_loss_px = 1.0;  // Huber scale of the reprojection residuals.
  // After a first solve, a view with a marker reprojecting farther than this (px) is taken for
  // a stray or misidentified wand and dropped before the final solve.
  double outlier_threshold_px = 2.0;
  int max_iterations = 100;
  int num_threads = 2;

  Status Check() const;
};

// The quality of one camera after the solve.
struct CameraCalibrationQuality {
  std::string name;
  // False when the camera could not be solved (too few views, or no wand frames shared with
  // the solved cameras): its CameraModel is then the nominal lens at the world origin and must
  // not be used; a warning names it.
  bool solved = false;
  int views = 0;                     // Wand views of this camera in the solve.
  double reprojection_rms_px = 0.0;  // Over the views in the solve: sqrt(mean |error|^2),
                                     // |error| the 2D pixel distance of one marker.
  double coverage = 0.0;             // Fraction of coverage cells with wand views.
  std::vector<int> cell_views;       // coverage_rows x coverage_cols, row-major.
  std::string rating;                // "excellent", "good", "fair" or "poor".
  std::string advice;                // Plain advice, "" when none is needed, e.g.
                                     // "wave lower left of its view".
};

struct WandCalibrationReport {
  std::vector<CameraCalibrationQuality> cameras;
  double reprojection_rms_px = 0.0;  // Whole rig.
  // Wand length of every frame seen by two or more cameras, triangulated with the result,
  // minus the true length (mm): mean and standard deviation (first-to-last marker).
  double wand_length_error_mm_mean = 0.0;
  double wand_length_error_mm_std = 0.0;
  int frames_total = 0;   // Wand frames offered.
  int frames_used = 0;    // Chosen for the solve.
  int outlier_views = 0;  // Views dropped as strays after the first solve.
  double solve_seconds = 0.0;
  // Ceres' account of the final solve: iterations, final cost, termination.
  std::string solver_summary;
  std::string rig_rating;             // The worst camera's rating.
  std::vector<std::string> warnings;  // e.g. "cam_3: only 120 wand views (want 300)".

  // The final table (one line per camera: views, RMS, coverage, rating, advice) and the rig's
  // figures, for the terminal.
  std::string Table() const;
};

struct WandCalibrationResult {
  // Solved cameras, in the order of the input names. The world frame is arbitrary (the frame
  // of the root camera, the one with the strongest pair geometry) until the floor calibration
  // moves it; lengths are in mm. An unsolved camera (see CameraCalibrationQuality::solved)
  // holds its nominal lens at the origin.
  std::vector<CameraModel> cameras;
  WandCalibrationReport report;
};

// Progress lines while solving ("initial estimate: 8 of 8 cameras", "bundle adjustment: ...").
using CalibrationProgress = std::function<void(const std::string& line)>;

// Solves the rig from wand samples. `names` and `nominal` give each camera (index = camera in
// the samples) its name and nominal lens.
StatusOr<WandCalibrationResult> CalibrateFromWand(std::span<const WandSample> samples,
                                                  const CalibrationTarget& wand,
                                                  const std::vector<std::string>& names,
                                                  const std::vector<Intrinsics>& nominal,
                                                  const WandCalibrationOptions& options,
                                                  const CalibrationProgress& progress = {});

// The usual approach without global adjustment, as a baseline: each camera pair in the same
// spanning tree calibrated on its own (essential matrix, then a two-camera refinement of the
// pair's relative pose and both lenses), scaled by the wand, and chained camera to camera from
// the tree's root; each camera keeps the lens of the pair that joined it to the tree (the root
// that of its first pair). The same report is filled in for comparison (wand poses fitted
// against the chained cameras).
StatusOr<WandCalibrationResult> CalibrateFromWandPairwise(std::span<const WandSample> samples,
                                                          const CalibrationTarget& wand,
                                                          const std::vector<std::string>& names,
                                                          const std::vector<Intrinsics>& nominal,
                                                          const WandCalibrationOptions& options);

// Live feedback while the wand is waved: wand views and image coverage per camera so far.
class WandCoverage {
 public:
  WandCoverage(std::vector<std::string> names, std::vector<Intrinsics> nominal, int cols, int rows);
  void Add(const WandSample& sample);
  int Views(int camera) const;
  double Coverage(int camera) const;  // Fraction of cells with at least one view.
  // One line for the terminal: "cam_0 812 79% | cam_1 640 71% | ...".
  std::string Line() const;

 private:
  std::vector<std::string> names_;
  std::vector<Intrinsics> nominal_;
  int cols_;
  int rows_;
  std::vector<std::vector<int>> cells_;  // Per camera, rows x cols.
  std::vector<int> views_;
};

}  // namespace mocap::triangulation
