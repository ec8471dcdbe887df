// SPDX-License-Identifier: Apache-2.0
// The second skeleton solver, as studio packages and OpenSim's inverse kinematics do it: per
// frame, a global weighted least-squares fit of the skeleton's joint rotations (and the root's
// position) to every measured marker (Ceres), on the rigid hierarchy of core/skeleton_model.h.
// It lives in triangulation because that is where Ceres is (core uses Eigen only).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/marker_take.h"
#include "core/skeleton_model.h"
#include "core/skeleton_solver.h"
#include "core/status.h"

namespace mocap {

struct SkeletonFitOptions {
  // Robust loss: markers further than this from the model (mislabeled, a swap) weigh less
  // (Huber; 0: plain least squares).
  double huber_mm = 10.0;
  // A weak pull of every joint rotation towards the previous frame's (the static one on the
  // first frame): a rotation no marker constrains (a segment whose markers are all missing) then
  // stays where it was instead of wandering. Weight in mm of marker error per radian.
  double smoothness_mm_per_rad = 1.0;
  int max_iterations = 50;
  // Start each frame from the seed's solution where it solved a segment (so a bad frame does not
  // carry over), otherwise from the previous frame. false: always the previous frame.
  bool start_from_seed = true;
  // Per marker weight by name (absent: 1); a weight of 0 leaves the marker out.
  std::vector<std::pair<std::string, double>> marker_weights;
  // Fewer measured markers than this in a frame: the frame is not solved (every segment
  // invalid, with that message).
  int min_markers = 4;

  Status Check() const;
};

// One fit per frame (the problem is built once per take; each frame only swaps the blocks of
// missing markers in and out, then Ceres solves with DENSE_NORMAL_CHOLESKY, which allocates inside
// every Solve: the per-frame allocation this solver cannot avoid). The prior refers to the last
// solved frame, so frames may be solved in any order. Segments whose subtree (the segment and its
// descendants) has no measured marker in a frame are marked invalid with a message naming the
// segment ("no marker on l_hand or below it"); the rest is solved. Marker residuals of the fit are
// in the pose's SkeletonPose via ComputeMarkerResiduals like any solver's.
class OptimizingSkeletonSolver final : public SkeletonSolver {
 public:
  // Errors: SkeletonModel::Create's, options fail Check(), a weight names an unknown marker.
  static StatusOr<std::unique_ptr<OptimizingSkeletonSolver>> Create(
      const SkeletonTemplate& skeleton, const SubjectCalibration& calibration,
      const SkeletonFitOptions& options = {});
  ~OptimizingSkeletonSolver() override;

  Status Solve(const MarkerTake& take, int64_t frame, SkeletonPose* pose) override;
  SkeletonPose MakePose() const override;
  void Reset() override;
  const SkeletonTemplate& skeleton() const override;
  const SubjectCalibration& calibration() const override;
  const char* name() const override { return "optimize"; }

  const SkeletonModel& model() const;
  // Of the last Solve: final cost (0.5 * sum of squared weighted residuals, mm^2), iterations.
  double last_cost() const;
  int last_iterations() const;

 private:
  OptimizingSkeletonSolver();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
