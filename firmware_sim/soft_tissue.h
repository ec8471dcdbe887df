// SPDX-License-Identifier: Apache-2.0
// Soft-tissue artefact: markers ride on skin, not bone. Each marker moves relative to its
// segment by the inertia of the tissue under it (it lags the segment's acceleration) and by the
// skin sliding as the segment's proximal joint turns; both largest on the thigh and upper arm.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/marker_set.h"
#include "core/rigid3d.h"
#include "core/status.h"
#include "firmware_sim/body.h"

namespace mocap::sim {

// Magnitudes follow the soft-tissue-artefact literature: thigh markers move 10-30 mm against
// the femur in gait and faster tasks, shank markers 5-15 mm, pelvis and trunk markers a few mm,
// markers over bony landmarks (head, hands, feet, the tibial crest) 1-2 mm (A. Leardini et al.,
// "Human movement analysis using stereophotogrammetry. Part 3. Soft tissue artifact
// assessment and compensation", Gait & Posture 21 (2005) 212-225; A. Cappozzo et al., "Position
// and orientation in space of bones during movement: experimental artefacts", Clin. Biomech.
// 11 (1996) 90-100). The tissue under a marker is modelled as a mass on a spring at the
// wobbling-mass frequencies reported for the limbs (5-15 Hz): its quasi-static deflection under
// an acceleration a is a / (2 pi f)^2 (8 mm on the thigh at 12 m/s^2, a grand battement).
struct SoftTissueOptions {
  bool enabled = true;
  // Natural frequency of the tissue (Hz) per segment class.
  double thigh_upper_arm_hz = 6;
  double shank_forearm_hz = 10;
  double trunk_hz = 12;  // Pelvis, spine, neck, clavicles.
  double bony_hz = 25;   // Head, hands, feet.
  // Skin sliding with the rotation of the segment's proximal joint (mm per radian).
  double thigh_upper_arm_mm_per_rad = 4;
  double shank_forearm_mm_per_rad = 2;
  double trunk_mm_per_rad = 1;
  double bony_mm_per_rad = 0.5;
  // No marker moves farther than this from its place on the segment.
  double max_offset_mm = 15;

  Status Check() const;
};

// The segment class of a segment for the options above.
enum class TissueClass { kThighUpperArm, kShankForearm, kTrunk, kBony };
TissueClass TissueClassOf(int segment);

// Per-marker soft tissue of one performer: each marker gets a seeded compliance (0.5-1.5 times
// its class's) and a sliding direction along the skin.
class SoftTissue {
 public:
  SoftTissue(const SoftTissueOptions& options, const std::vector<int>& marker_segment,
             const std::vector<Eigen::Vector3d>& marker_in_segment_mm, uint64_t seed);

  const SoftTissueOptions& options() const { return options_; }

  using SegmentPoses = std::array<Rigid3d, kNumSegments>;

  // The tissue follows the segment's acceleration as the tissue itself filters it: what is
  // slower than its own frequency f passes, what is faster averages out. The acceleration is
  // taken Gaussian-smoothed over the tissue's time constant 1 / (2 pi f) (the second derivative
  // of that Gaussian applied to the anchor's path), so a kink in a clip's velocity (a change of
  // supporting foot, a landing) spreads over tens of milliseconds, as a 6-25 Hz tissue does,
  // instead of jumping in one frame. The path is sampled every kSampleStepS over
  // +-kSamples steps.
  static constexpr double kSampleStepS = 0.004;
  static constexpr int kSamples = 20;  // Each side: 80 ms covers 3 sigma of the 6 Hz class.

  // Offsets of every marker from its nominal place, in its segment's frame (mm), at time t:
  // `now` are the segment poses at t, `path(j)` the poses at t_c + j kSampleStepS for j in
  // -kSamples..kSamples (t_c = t, or a little later at the start of a clip, where the samples
  // would be before it), `local_rotation` the joint rotations at t. Resizes `offsets`.
  void Offsets(const SegmentPoses& now, const std::vector<SegmentPoses>& path,
               const std::array<Eigen::Quaterniond, kNumSegments>& local_rotation,
               std::vector<Eigen::Vector3d>* offsets) const;

 private:
  SoftTissueOptions options_;
  std::vector<int> segment_;
  std::vector<TissueClass> class_;
  // Per class, the weights turning path samples into the smoothed acceleration.
  std::array<std::array<double, 2 * kSamples + 1>, 4> weights_{};
  std::vector<Eigen::Vector3d> anchor_in_segment_mm_;
  std::vector<double> compliance_;                // (1/omega^2) in s^2, seeded per marker.
  std::vector<double> slide_mm_per_rad_;          // Seeded per marker.
  std::vector<Eigen::Vector3d> slide_direction_;  // Unit, segment frame, along the skin.
};

}  // namespace mocap::sim
