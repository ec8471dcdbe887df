// SPDX-License-Identifier: Apache-2.0
// Soft-tissue artefact: inertial lag of the tissue and skin sliding, per marker.
#include "firmware_sim/soft_tissue.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr uint64_t kTissueStream = 0x5449535355ull;  // "TISSU"

}  // namespace

Status SoftTissueOptions::Check() const {
  for (double hz : {thigh_upper_arm_hz, shank_forearm_hz, trunk_hz, bony_hz}) {
    if (!(hz >= 0.5 && hz <= 1000.0)) {
      return Status::Error("soft tissue: natural frequencies must be in [0.5, 1000] Hz");
    }
  }
  for (double g :
       {thigh_upper_arm_mm_per_rad, shank_forearm_mm_per_rad, trunk_mm_per_rad, bony_mm_per_rad}) {
    if (!(g >= 0.0 && g <= 100.0)) {
      return Status::Error("soft tissue: sliding gains must be in [0, 100] mm per radian");
    }
  }
  if (!(max_offset_mm >= 0.0 && max_offset_mm <= 100.0)) {
    return Status::Error("soft tissue: max_offset_mm must be in [0, 100]");
  }
  return Status::Ok();
}

TissueClass TissueClassOf(int segment) {
  switch (segment) {
    case kLThigh:
    case kRThigh:
    case kLUpperArm:
    case kRUpperArm:
      return TissueClass::kThighUpperArm;
    case kLShank:
    case kRShank:
    case kLForearm:
    case kRForearm:
      return TissueClass::kShankForearm;
    case kHead:
    case kLHand:
    case kRHand:
    case kLFoot:
    case kRFoot:
      return TissueClass::kBony;
    default:
      return TissueClass::kTrunk;
  }
}

SoftTissue::SoftTissue(const SoftTissueOptions& options, const std::vector<int>& marker_segment,
                       const std::vector<Eigen::Vector3d>& marker_in_segment_mm, uint64_t seed)
    : options_(options), segment_(marker_segment), anchor_in_segment_mm_(marker_in_segment_mm) {
  const size_t n = segment_.size();
  for (int segment : segment_) class_.push_back(TissueClassOf(segment));
  // The second derivative of a Gaussian of sigma 1 / (2 pi f), sampled, then scaled so that a
  // path x = a t^2 / 2 gives exactly a (the weights sum to 0, their first moment is 0).
  const double class_hz[4] = {options_.thigh_upper_arm_hz, options_.shank_forearm_hz,
                              options_.trunk_hz, options_.bony_hz};
  for (int c = 0; c < 4; ++c) {
    const double sigma = 1.0 / (2.0 * std::numbers::pi * class_hz[c]);
    auto& w = weights_[static_cast<size_t>(c)];
    double sum = 0.0;
    for (int j = -kSamples; j <= kSamples; ++j) {
      const double x = j * kSampleStepS;
      const double g = std::exp(-0.5 * x * x / (sigma * sigma));
      w[static_cast<size_t>(j + kSamples)] = (x * x / (sigma * sigma) - 1.0) * g;
      sum += w[static_cast<size_t>(j + kSamples)];
    }
    double second_moment = 0.0;
    for (int j = -kSamples; j <= kSamples; ++j) {
      double& v = w[static_cast<size_t>(j + kSamples)];
      v -= sum / (2 * kSamples + 1);
      const double x = j * kSampleStepS;
      second_moment += v * 0.5 * x * x;
    }
    for (double& v : w) v /= second_moment;
  }
  compliance_.assign(n, 0.0);
  slide_mm_per_rad_.assign(n, 0.0);
  slide_direction_.assign(n, Eigen::Vector3d::UnitX());
  for (size_t m = 0; m < n; ++m) {
    SplitMix64 rng(HashKeys({seed, kTissueStream, m}));
    double hz = options_.trunk_hz, slide = options_.trunk_mm_per_rad;
    switch (TissueClassOf(segment_[m])) {
      case TissueClass::kThighUpperArm:
        hz = options_.thigh_upper_arm_hz;
        slide = options_.thigh_upper_arm_mm_per_rad;
        break;
      case TissueClass::kShankForearm:
        hz = options_.shank_forearm_hz;
        slide = options_.shank_forearm_mm_per_rad;
        break;
      case TissueClass::kBony:
        hz = options_.bony_hz;
        slide = options_.bony_mm_per_rad;
        break;
      case TissueClass::kTrunk:
        break;
    }
    const double omega = 2.0 * std::numbers::pi * hz;
    compliance_[m] = rng.Uniform(0.5, 1.5) / (omega * omega);
    slide_mm_per_rad_[m] = slide * rng.Uniform(0.5, 1.5);
    // Sliding is along the skin: perpendicular to the marker's direction from the segment's
    // long axis (its segment-frame position with the axial component removed is the outward
    // normal; for segments whose long axis is not z this is still a tangent-ish direction).
    Eigen::Vector3d normal = anchor_in_segment_mm_[m];
    if (normal.squaredNorm() < 1e-6) normal = Eigen::Vector3d::UnitX();
    normal.normalize();
    Eigen::Vector3d random(rng.Normal(), rng.Normal(), rng.Normal());
    Eigen::Vector3d tangent = random - random.dot(normal) * normal;
    if (tangent.squaredNorm() < 1e-9) tangent = normal.unitOrthogonal();
    slide_direction_[m] = tangent.normalized();
  }
}

void SoftTissue::Offsets(const SegmentPoses& now, const std::vector<SegmentPoses>& path,
                         const std::array<Eigen::Quaterniond, kNumSegments>& local_rotation,
                         std::vector<Eigen::Vector3d>* offsets) const {
  const size_t n = segment_.size();
  offsets->resize(n);
  if (!options_.enabled || path.size() != 2 * kSamples + 1) {
    std::fill(offsets->begin(), offsets->end(), Eigen::Vector3d::Zero());
    return;
  }
  for (size_t m = 0; m < n; ++m) {
    const size_t s = static_cast<size_t>(segment_[m]);
    const Eigen::Vector3d& anchor = anchor_in_segment_mm_[m];
    const auto& w = weights_[static_cast<size_t>(class_[m])];
    // The smoothed acceleration of the anchor point (mm/s^2, world), and the tissue's lag.
    Eigen::Vector3d accel_world = Eigen::Vector3d::Zero();
    for (size_t j = 0; j < path.size(); ++j) {
      if (w[j] != 0.0) accel_world += w[j] * (path[j][s] * anchor);
    }
    const Eigen::Vector3d lag_in_segment =
        now[s].rotation.conjugate() * (-compliance_[m] * accel_world);
    // Skin sliding with the proximal joint's rotation angle (the pelvis has no parent joint).
    double angle = 0.0;
    if (s != kPelvis) {
      const double c = std::min(1.0, std::abs(local_rotation[s].normalized().w()));
      angle = 2.0 * std::acos(c);
    }
    Eigen::Vector3d offset = lag_in_segment + slide_mm_per_rad_[m] * angle * slide_direction_[m];
    const double norm = offset.norm();
    if (norm > options_.max_offset_mm) offset *= options_.max_offset_mm / norm;
    (*offsets)[m] = offset;
  }
}

}  // namespace mocap::sim
