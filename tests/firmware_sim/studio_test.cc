// SPDX-License-Identifier: Apache-2.0
// The simulated studio's imperfections against their own truth: exposures at each camera's own
// instants (trigger delays and jitter, free run with phases and drift), device clocks that drift,
// drops at the default rate, soft tissue within its stated range and following the segments'
// acceleration, worn markers at their rate, glints that flash; every default pinned so that a
// change making the simulator easier fails here; the ideal world switching every effect off.
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "firmware_sim/sim_options.h"
#include "firmware_sim/sim_world.h"
#include "firmware_sim/soft_tissue.h"

namespace mocap::sim {
namespace {

std::unique_ptr<SimWorld> MakeWorld(const SimWorldOptions& options) {
  auto world = SimWorld::Create(options);
  EXPECT_TRUE(world.ok()) << world.message();
  return world.ok() ? std::move(world).value() : nullptr;
}

// Every default of the simulated studio, with the source of the number in the header that
// declares it. Changing one here is changing the studio: do it only with a source, and never to
// make a figure look better.
TEST(StudioDefaults, ArePinned) {
  const SimWorldOptions o;
  EXPECT_EQ(o.num_cameras, 8);
  EXPECT_EQ(o.fps, 120);
  EXPECT_EQ(o.sync, "trigger");
  EXPECT_EQ(o.exposure_us, 500);
  EXPECT_EQ(o.trigger_delay_spread_us, 10);
  EXPECT_EQ(o.trigger_jitter_us, 1);
  EXPECT_EQ(o.clock_offset_max_us, 300);
  EXPECT_EQ(o.clock_drift_ppm, 30);
  EXPECT_EQ(o.clock_jitter_us, 20);
  EXPECT_EQ(o.drop_probability, 5e-4);
  EXPECT_EQ(o.performers, 0);
  EXPECT_EQ(o.glints_per_performer, 150);
  EXPECT_EQ(o.floor_frame_x_mm, -900);
  EXPECT_EQ(o.floor_frame_y_mm, -600);
  EXPECT_EQ(o.floor_frame_yaw_deg, 20);
  EXPECT_TRUE(o.soft_tissue.enabled);
  EXPECT_EQ(o.soft_tissue.thigh_upper_arm_hz, 6);
  EXPECT_EQ(o.soft_tissue.shank_forearm_hz, 10);
  EXPECT_EQ(o.soft_tissue.trunk_hz, 12);
  EXPECT_EQ(o.soft_tissue.bony_hz, 25);
  EXPECT_EQ(o.soft_tissue.thigh_upper_arm_mm_per_rad, 4);
  EXPECT_EQ(o.soft_tissue.shank_forearm_mm_per_rad, 2);
  EXPECT_EQ(o.soft_tissue.trunk_mm_per_rad, 1);
  EXPECT_EQ(o.soft_tissue.bony_mm_per_rad, 0.5);
  EXPECT_EQ(o.soft_tissue.max_offset_mm, 15);
  EXPECT_EQ(o.wear.worn_fraction, 0.1);
  EXPECT_EQ(o.wear.reflectivity_min, 0.55);
  EXPECT_EQ(o.wear.reflectivity_max, 0.85);
  EXPECT_EQ(o.wear.patch_radius_min_deg, 25);
  EXPECT_EQ(o.wear.patch_radius_max_deg, 50);
  EXPECT_EQ(o.wear.patch_contrast_min, 0.15);
  EXPECT_EQ(o.wear.patch_contrast_max, 0.5);
  const RenderOptions& r = o.render;
  EXPECT_EQ(r.sensor.full_well_e, 13500);  // CMV2000 datasheet.
  EXPECT_EQ(r.sensor.read_noise_e, 13);
  EXPECT_EQ(r.sensor.analog_gain, 2);
  EXPECT_EQ(r.sensor.prnu_fraction, 0.01);
  EXPECT_EQ(r.sensor.dsnu_e, 13.3);
  EXPECT_EQ(r.sensor.dark_current_e_per_s, 125);
  EXPECT_EQ(r.sensor.hot_pixel_fraction, 2e-5);
  EXPECT_EQ(r.sensor.hot_pixel_min_dn, 20);
  EXPECT_EQ(r.sensor.black_level_dn, 4);
  EXPECT_TRUE(r.sensor.shot_noise);
  EXPECT_TRUE(r.sensor.fixed_pattern);
  EXPECT_TRUE(r.vignetting.enabled);
  EXPECT_EQ(r.vignetting.corner_relative_illumination, 0.5);
  EXPECT_EQ(r.background_dn, 6);
  EXPECT_EQ(r.extra_read_noise_dn, 0);
  EXPECT_EQ(r.marker_peak, 200);
  EXPECT_EQ(r.reference_depth_mm, 4300);
  EXPECT_EQ(r.brightness_exponent, 2);
  EXPECT_EQ(r.peak_variation, 0.08);
  EXPECT_EQ(r.strobe_beam_half_angle_deg, 45);
  EXPECT_EQ(r.blur_sigma_px, 0.7);
  EXPECT_EQ(r.strays_per_camera, 3);
  EXPECT_TRUE(r.occlusion);
  EXPECT_TRUE(r.partial_occlusion);
  EXPECT_EQ(r.marker_radius_mm, 7.25);
  EXPECT_EQ(r.occlusion_shrink_mm, 0);
  EXPECT_TRUE(r.strobes.in_view);
  EXPECT_EQ(r.strobes.ring_radius_mm, 50);
  EXPECT_EQ(r.strobes.leds, 24);
  EXPECT_EQ(r.strobes.led_radius_mm, 2.5);
  EXPECT_EQ(r.strobes.led_peak_dn, 12000);
  EXPECT_EQ(r.strobes.glow_dn, 800);
  EXPECT_TRUE(r.floor.enabled);
  EXPECT_EQ(r.floor.normal_reflectance, 0.04);
  EXPECT_EQ(r.floor.roughness_blur_px, 1.5);
  EXPECT_EQ(r.floor.floor_z_mm, 0);
  EXPECT_EQ(r.glints.peak_dn, 1000);
  EXPECT_EQ(r.glints.lobe_sigma_deg, 3);
  EXPECT_EQ(r.glints.radius_mm, 3);
  // Derived: 26.5 electrons per grey level, 0.49 grey levels of read noise.
  EXPECT_NEAR(r.sensor.ElectronsPerDn(), 26.47, 0.01);
}

TEST(StudioDefaults, IdealTurnsEveryEffectOff) {
  const SimWorldOptions o = SimWorldOptions{}.Ideal();
  EXPECT_TRUE(o.Check().ok()) << o.Check().message();
  EXPECT_EQ(o.exposure_us, 0);
  EXPECT_EQ(o.trigger_delay_spread_us, 0);
  EXPECT_EQ(o.trigger_jitter_us, 0);
  EXPECT_EQ(o.clock_drift_ppm, 0);
  EXPECT_EQ(o.drop_probability, 0);
  EXPECT_FALSE(o.soft_tissue.enabled);
  EXPECT_EQ(o.wear.worn_fraction, 0);
  EXPECT_EQ(o.glints_per_performer, 0);
  EXPECT_FALSE(o.render.sensor.shot_noise);
  EXPECT_FALSE(o.render.sensor.fixed_pattern);
  EXPECT_EQ(o.render.sensor.hot_pixel_fraction, 0);
  EXPECT_FALSE(o.render.vignetting.enabled);
  EXPECT_FALSE(o.render.partial_occlusion);
  EXPECT_FALSE(o.render.strobes.in_view);
  EXPECT_FALSE(o.render.floor.enabled);
  EXPECT_EQ(o.render.brightness_exponent, 1);
  EXPECT_EQ(o.render.extra_read_noise_dn, 2);
  // The same world as the simulator had before: the markers sit on bone.
  const auto world = MakeWorld(o);
  ASSERT_NE(world, nullptr);
  const PerformerState state = world->StateAt(1.3);
  for (size_t m = 0; m < state.markers_world_mm.size(); ++m) {
    EXPECT_EQ(state.markers_world_mm[m], state.markers_on_bone_world_mm[m]);
  }
  for (int m = 0; m < static_cast<int>(state.markers_world_mm.size()); ++m) {
    EXPECT_FALSE(world->IsWorn(m));
  }
}

TEST(StudioOptions, EveryKeyRoundTripsAndBadOnesNameTheKey) {
  SimWorldOptions options;
  for (const SimOptionKey& key : SimOptionKeys()) {
    if (key.name == "ideal") continue;
    const std::string text = SimOptionText(key.name, options);
    EXPECT_FALSE(text.empty()) << key.name;
    SimWorldOptions copy;
    EXPECT_TRUE(ApplySimOption(key.name, text, &copy).ok()) << key.name;
    EXPECT_EQ(SimOptionText(key.name, copy), text) << key.name;
    EXPECT_FALSE(key.description.empty()) << key.name;
  }
  EXPECT_TRUE(ApplySimOption("shot_noise", "0", &options).ok());
  EXPECT_FALSE(options.render.sensor.shot_noise);
  EXPECT_TRUE(ApplySimOption("sync", "free_run", &options).ok());
  EXPECT_EQ(options.sync, "free_run");
  const Status bad = ApplySimOption("shot_noise", "maybe", &options);
  EXPECT_NE(bad.message().find("'shot_noise'"), std::string::npos) << bad.message();
  const Status unknown = ApplySimOption("shotnoise", "1", &options);
  EXPECT_NE(unknown.message().find("known:"), std::string::npos) << unknown.message();
  SimWorldOptions ideal;
  EXPECT_TRUE(ApplySimOption("ideal", "1", &ideal).ok());
  EXPECT_FALSE(ideal.render.strobes.in_view);
}

// Triggered: every camera starts exposing after its own fixed delay (within the spread) plus a
// microsecond of jitter; the middle of the exposure is half the exposure later.
TEST(StudioTiming, TriggeredExposuresStartWithinTheDelaySpread) {
  SimWorldOptions options;
  options.seconds = 10;
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  std::vector<double> delays;
  for (int c = 0; c < world->num_cameras(); ++c) {
    double sum = 0, sum2 = 0;
    const int64_t n = world->num_frames();
    for (int64_t k = 0; k < n; ++k) {
      const double d = static_cast<double>(world->ExposureStartNs(c, k) - world->ExposureTimeNs(k));
      sum += d;
      sum2 += d * d;
      EXPECT_EQ(world->ExposureMidNs(c, k) - world->ExposureStartNs(c, k), 250'000);
    }
    const double mean = sum / static_cast<double>(n);
    const double sigma = std::sqrt(sum2 / static_cast<double>(n) - mean * mean);
    EXPECT_GE(mean, -300.0);
    EXPECT_LE(mean, 10e3 + 300.0);
    EXPECT_NEAR(sigma, 1e3, 0.1e3);
    delays.push_back(mean);
  }
  // The delays differ between cameras (not one shared offset).
  const auto [lo, hi] = std::minmax_element(delays.begin(), delays.end());
  EXPECT_GT(*hi - *lo, 3e3);
}

// Free run: each camera exposes on its own phase within the frame period and at its own rate,
// so two cameras' frame k were exposed up to a period apart and slide against each other.
TEST(StudioTiming, FreeRunningCamerasExposeAtTheirOwnPhaseAndRate) {
  SimWorldOptions options;
  options.sync = kSyncFreeRun;
  options.seconds = 60;
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  const double period_ns = 1e9 / options.fps;
  std::vector<double> phases;
  const int64_t last = world->num_frames() - 1;
  for (int c = 0; c < world->num_cameras(); ++c) {
    const double phase = static_cast<double>(world->ExposureStartNs(c, 0));
    EXPECT_GE(phase, 0.0);
    EXPECT_LT(phase, period_ns);
    phases.push_back(phase);
    // The rate: the frame clock is the device clock, off by up to +-30 ppm.
    const double span = static_cast<double>(world->ExposureStartNs(c, last)) - phase;
    const double rate_error = span / (static_cast<double>(last) * period_ns) - 1.0;
    EXPECT_NEAR(rate_error, world->ClockRateError(c), 1e-9);
    EXPECT_LE(std::abs(rate_error), 30e-6 + 1e-9);
  }
  const auto [lo, hi] = std::minmax_element(phases.begin(), phases.end());
  EXPECT_GT(*hi - *lo, 0.3 * period_ns);  // Spread over the period, not synchronous.
}

// Device timestamps follow each camera's clock: offset plus a drifting rate, with jitter.
TEST(StudioTiming, DeviceClocksDriftAtTheirRate) {
  SimWorldOptions options;
  options.seconds = 60;
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  int drifting = 0;
  for (int c = 0; c < world->num_cameras(); ++c) {
    // Least-squares slope of timestamp against exposure start over the take.
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    const int64_t n = world->num_frames();
    for (int64_t k = 0; k < n; ++k) {
      const double x = static_cast<double>(world->ExposureStartNs(c, k)) * 1e-9;
      const double y = static_cast<double>(world->DeviceTimestampNs(c, k)) * 1e-9;
      sx += x;
      sy += y;
      sxx += x * x;
      sxy += x * y;
    }
    const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    EXPECT_NEAR(slope - 1.0, world->ClockRateError(c), 0.3e-6);
    drifting += std::abs(world->ClockRateError(c)) > 3e-6 ? 1 : 0;
  }
  EXPECT_GE(drifting, 5);
}

TEST(StudioDrops, DefaultRateIsOneFrameInTwoThousand) {
  SimWorldOptions options;
  options.seconds = 120;
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  int64_t dropped = 0, total = 0;
  for (int c = 0; c < world->num_cameras(); ++c) {
    for (int64_t k = 0; k < world->num_frames(); ++k) {
      dropped += world->IsDropped(c, k) ? 1 : 0;
      ++total;
    }
  }
  const double expected = 5e-4 * static_cast<double>(total);  // 57.6
  EXPECT_NEAR(static_cast<double>(dropped), expected, 4.0 * std::sqrt(expected));
}

// Soft tissue: every offset within the stated bound, none in the static trial, larger on the
// thigh and upper arm than on bony landmarks, and the inertial part against the acceleration.
TEST(SoftTissue, OffsetsStayInRangeAreLargestOnThighAndUpperArmAndFollowAcceleration) {
  SimWorldOptions options;
  options.motion = "grand_battement";
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  const MarkerSet& set = world->marker_set();
  std::map<TissueClass, std::pair<double, int>> sum_sq;
  double worst = 0.0;
  for (double t = 0.05; t < 3.95; t += 0.01) {
    const PerformerState state = world->StateAt(t);
    for (size_t m = 0; m < set.markers.size(); ++m) {
      const double offset = (state.markers_world_mm[m] - state.markers_on_bone_world_mm[m]).norm();
      worst = std::max(worst, offset);
      auto& [s2, n] = sum_sq[TissueClassOf(BodySegmentIndex(set.markers[m].segment))];
      s2 += offset * offset;
      ++n;
    }
  }
  const auto rms = [&](TissueClass c) {
    return std::sqrt(sum_sq[c].first / std::max(1, sum_sq[c].second));
  };
  std::printf(
      "soft tissue RMS: thigh/upper arm %.2f mm, shank/forearm %.2f, trunk %.2f, "
      "bony %.2f; worst %.2f mm\n",
      rms(TissueClass::kThighUpperArm), rms(TissueClass::kShankForearm), rms(TissueClass::kTrunk),
      rms(TissueClass::kBony), worst);
  EXPECT_LE(worst, options.soft_tissue.max_offset_mm + 1e-9);
  EXPECT_GT(worst, 5.0);  // "A few mm" at least somewhere in a grand battement.
  EXPECT_GT(rms(TissueClass::kThighUpperArm), 1.5 * rms(TissueClass::kBony));
  EXPECT_GT(rms(TissueClass::kThighUpperArm), rms(TissueClass::kShankForearm));
  EXPECT_GT(rms(TissueClass::kThighUpperArm), 1.0);
  EXPECT_LT(rms(TissueClass::kBony), 2.0);

  // The static trial: still, near-neutral: offsets well under a millimetre or two.
  options.motion = "static";
  const auto still = MakeWorld(options);
  ASSERT_NE(still, nullptr);
  double still_worst = 0.0;
  for (double t = 0.1; t < 2.0; t += 0.1) {
    const PerformerState state = still->StateAt(t);
    for (size_t m = 0; m < state.markers_world_mm.size(); ++m) {
      still_worst = std::max(
          still_worst, (state.markers_world_mm[m] - state.markers_on_bone_world_mm[m]).norm());
    }
  }
  EXPECT_LT(still_worst, 2.0);
}

// The inertial part alone: a segment accelerating at a gives a lag of a / (2 pi f)^2 against
// it (with the seeded compliance of 0.5..1.5 of the class's).
TEST(SoftTissue, InertialLagOpposesTheAccelerationAtTheTissueFrequency) {
  SoftTissueOptions options;
  options.thigh_upper_arm_mm_per_rad = 0;  // No sliding: the lag alone.
  const std::vector<int> segment = {kLThigh};
  const std::vector<Eigen::Vector3d> anchor = {Eigen::Vector3d(60, 0, -200)};
  const SoftTissue tissue(options, segment, anchor, 3);
  // The thigh translating with 10 m/s^2 along world +X.
  const double a_mm = 10000.0;
  const auto pose_at = [&](double t) {
    SoftTissue::SegmentPoses poses;
    poses[kLThigh] =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.5 * a_mm * t * t, 0, 0));
    return poses;
  };
  std::array<Eigen::Quaterniond, kNumSegments> rotation;
  rotation.fill(Eigen::Quaterniond::Identity());
  std::vector<Eigen::Vector3d> offsets;
  std::vector<SoftTissue::SegmentPoses> path;
  for (int j = -SoftTissue::kSamples; j <= SoftTissue::kSamples; ++j) {
    path.push_back(pose_at(1.0 + j * SoftTissue::kSampleStepS));
  }
  tissue.Offsets(pose_at(1.0), path, rotation, &offsets);
  const double omega = 2.0 * std::numbers::pi * options.thigh_upper_arm_hz;
  const double nominal = a_mm / (omega * omega);  // 7.0 mm
  EXPECT_LT(offsets[0].x(), -0.5 * nominal);
  EXPECT_GT(offsets[0].x(), -1.5 * nominal);
  EXPECT_NEAR(offsets[0].y(), 0.0, 1e-6);
  EXPECT_NEAR(offsets[0].z(), 0.0, 1e-6);
}

// The tissue follows the segment over its own time constant: no marker spikes out and back in a
// frame (its offset's second difference between 120 Hz frames stays small against its steps),
// neither at the start of a clip (where the sampled path cannot look back) nor where a clip's
// supporting foot changes (a kink in its velocity). A landing may move the tissue fast (the
// tissue keeps the velocity the bone loses), but smoothly.
TEST(SoftTissue, OffsetsChangeSmoothlyFromFrameToFrame) {
  for (const char* motion : {"walk", "arabesque", "grand_battement", "manege"}) {
    SimWorldOptions options;
    options.motion = motion;
    const auto world = MakeWorld(options);
    ASSERT_NE(world, nullptr);
    const double dt = 1.0 / 120.0;
    std::vector<std::vector<Eigen::Vector3d>> offsets;
    for (double t = 0.0; t < 3.0; t += dt) {
      const PerformerState state = world->StateAt(t);
      offsets.emplace_back();
      for (size_t m = 0; m < state.markers_world_mm.size(); ++m) {
        offsets.back().push_back(state.markers_world_mm[m] - state.markers_on_bone_world_mm[m]);
      }
    }
    double worst_step = 0.0, worst_spike = 0.0;
    for (size_t k = 1; k + 1 < offsets.size(); ++k) {
      for (size_t m = 0; m < offsets[k].size(); ++m) {
        worst_step = std::max(worst_step, (offsets[k][m] - offsets[k - 1][m]).norm());
        worst_spike = std::max(
            worst_spike, (offsets[k][m] - 0.5 * (offsets[k - 1][m] + offsets[k + 1][m])).norm());
      }
    }
    std::printf("%s: soft tissue's largest step between frames %.2f mm, largest spike %.2f mm\n",
                motion, worst_step, worst_spike);
    EXPECT_LT(worst_spike, 0.5 * worst_step + 0.5) << motion;
  }
}

TEST(MarkerWear, AboutTheStatedShareOfMarkersIsWorn) {
  int worn = 0, total = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    SimWorldOptions options;
    options.seed = seed;
    options.seconds = 0.1;
    const auto world = MakeWorld(options);
    ASSERT_NE(world, nullptr);
    for (int m = 0; m < static_cast<int>(world->marker_set().markers.size()); ++m) {
      worn += world->IsWorn(m) ? 1 : 0;
      ++total;
    }
  }
  const double expected = 0.1 * total;  // 144
  EXPECT_NEAR(worn, expected, 4.0 * std::sqrt(expected));
}

// Glints flash now and then in some camera, each for a few frames only (the sequins turn with
// the dancer), never most of them at once.
TEST(Glints, SequinsFlashBrieflyInSomeCameras) {
  SimWorldOptions options;
  options.motion = "pirouette";
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  const double sigma = options.render.glints.lobe_sigma_deg * std::numbers::pi / 180.0;
  int64_t flashes = 0, camera_frames = 0;
  const size_t cameras = world->cameras().size();
  std::vector<int> run(150 * cameras, 0);  // Consecutive frames in the lobe, per pair.
  int longest = 0;
  int64_t runs = 0;
  for (int64_t k = 0; k < world->num_frames(); ++k) {
    const PerformerState state =
        world->StateAt(static_cast<double>(world->ExposureMidNs(0, k)) * 1e-9);
    ASSERT_EQ(state.glints_world.size(), 150u);
    for (size_t c = 0; c < cameras; ++c) {
      const CameraModel& camera = world->cameras()[c];
      ++camera_frames;
      for (size_t g = 0; g < state.glints_world.size(); ++g) {
        const RenderGlint& glint = state.glints_world[g];
        const Eigen::Vector3d to_camera =
            (camera.center_in_world() - glint.position_world_mm).normalized();
        const bool lit =
            std::acos(std::clamp(glint.normal_world.dot(to_camera), -1.0, 1.0)) < 2.0 * sigma;
        int& r = run[g * cameras + c];
        if (lit && r == 0) ++runs;
        r = lit ? r + 1 : 0;
        longest = std::max(longest, r);
        flashes += lit ? 1 : 0;
      }
    }
  }
  const double per_camera_frame = static_cast<double>(flashes) / static_cast<double>(camera_frames);
  const double mean_run =
      static_cast<double>(flashes) / static_cast<double>(std::max<int64_t>(1, runs));
  std::printf(
      "glints within two lobe sigmas: %.3f per camera frame, %.1f frames on average "
      "(longest %d, while the dancer stands still)\n",
      per_camera_frame, mean_run, longest);
  EXPECT_GT(per_camera_frame, 0.05);  // A costume that glints, now and then.
  EXPECT_LT(per_camera_frame, 2.0);   // Not a mirror ball.
  EXPECT_LT(mean_run, 20.0);          // Flashes, not fixed lights.
}

// Two dancers: the duet's own two, or a solo clip danced by two. The second's markers follow the
// first's, named P2_<marker>, each riding its own performer's segments; both are rendered.
TEST(TwoPerformers, EachWearsTheMarkerSetOnTheirOwnBody) {
  for (const auto& [motion, performers] : {std::pair<std::string, int>{"lift", 0},
                                           std::pair<std::string, int>{"grand_battement", 2}}) {
    SimWorldOptions options;
    options.motion = motion;
    options.performers = performers;
    options.seconds = 1.0;
    const auto world = MakeWorld(options);
    ASSERT_NE(world, nullptr) << motion;
    EXPECT_EQ(world->num_performers(), 2) << motion;
    const MarkerSet& set = world->marker_set();
    ASSERT_EQ(set.markers.size(), 144u) << motion;
    EXPECT_EQ(set.markers[72].name, "P2_" + set.markers[0].name);
    EXPECT_EQ(world->PerformerOfMarker(71), 0);
    EXPECT_EQ(world->PerformerOfMarker(72), 1);
    const PerformerState state = world->StateAt(0.6);
    ASSERT_EQ(state.world_from_segment.size(), 2u * kNumSegments);
    ASSERT_EQ(state.capsules_world.size(), 2u * kNumSegments);
    EXPECT_EQ(state.glints_world.size(), 300u);
    // Marker m of each performer lies on bone where its template puts it on that performer's
    // segment, and the two performers are apart (the same marker on the two is never within 10 cm).
    double closest = 1e9;
    for (size_t m = 0; m < 72; ++m) {
      const size_t segment = static_cast<size_t>(BodySegmentIndex(set.markers[m].segment));
      for (size_t p = 0; p < 2; ++p) {
        const Eigen::Vector3d local =
            state.world_from_segment[p * kNumSegments + segment].Inverse() *
            state.markers_on_bone_world_mm[p * 72 + m];
        EXPECT_LT((local - set.markers[m].position_in_segment_mm).norm(), 1e-6);
      }
      closest =
          std::min(closest, (state.markers_world_mm[m] - state.markers_world_mm[72 + m]).norm());
    }
    EXPECT_GT(closest, 100.0) << motion;  // 138 mm in the lift, where they touch.
    // Both are in the images.
    std::vector<MarkerView> views;
    int seen[2] = {0, 0};
    for (int c = 0; c < world->num_cameras(); ++c) {
      world->Truth(c, 72, &views);
      ASSERT_EQ(views.size(), 144u);
      for (size_t m = 0; m < views.size(); ++m) seen[m / 72] += views[m].visible ? 1 : 0;
    }
    EXPECT_GT(seen[0], 100) << motion;
    EXPECT_GT(seen[1], 100) << motion;
  }
}

TEST(FloorFrame, LiesWhereTheCrewPutItAndTheTrueCalibrationFollows) {
  SimWorldOptions options;
  options.scene = kSceneFloorFrame;
  options.seconds = 0.1;
  const auto world = MakeWorld(options);
  ASSERT_NE(world, nullptr);
  const PerformerState state = world->StateAt(0.0);
  const Rigid3d floor_from_world = world->FloorFrameFromWorld();
  ASSERT_NE(world->target(), nullptr);
  for (size_t m = 0; m < state.markers_world_mm.size(); ++m) {
    const Eigen::Vector3d in_floor = floor_from_world * state.markers_world_mm[m];
    EXPECT_LT((in_floor - world->target()->markers[m].position_in_target_mm).norm(), 1e-9);
  }
  EXPECT_NEAR(state.markers_world_mm[0].x(), -900.0, 1e-9);  // The corner.
  EXPECT_NEAR(state.markers_world_mm[0].y(), -600.0, 1e-9);
  // The same camera seen in both frames projects the same point to the same pixel.
  const std::vector<CameraModel> in_floor = world->CamerasInFloorFrame();
  const Eigen::Vector3d p_world(300, 200, 1000);
  for (size_t c = 0; c < in_floor.size(); ++c) {
    const auto a = world->cameras()[c].ProjectFromWorld(p_world);
    const auto b = in_floor[c].ProjectFromWorld(floor_from_world * p_world);
    ASSERT_TRUE(a && b);
    EXPECT_LT((*a - *b).norm(), 1e-9);
  }
}

}  // namespace
}  // namespace mocap::sim
