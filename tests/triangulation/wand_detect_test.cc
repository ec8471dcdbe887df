// SPDX-License-Identifier: Apache-2.0
// Tests of wand identification against wands projected at random poses through distorted
// cameras, with stray centroids, missing, merged and saturated markers.
#include "triangulation/wand_detect.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_rig.h"

namespace mocap::triangulation {
namespace {

using ::testing::HasSubstr;
using testing::RingRig;

CalibrationTarget LoadTarget(const char* name) {
  StatusOr<CalibrationTarget> target = LoadBuiltinCalibrationTarget(name);
  EXPECT_TRUE(target.ok()) << target.message();
  return target.ok() ? *target : CalibrationTarget{};
}

// A uniformly random orientation, the centre anywhere in a 3 m x 3 m x 2.5 m volume above
// the floor (the ring of test cameras hangs at 2.5 m, 4 m from the centre).
Rigid3d RandomWandPose(std::mt19937& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> xy(-1500.0, 1500.0);
  std::uniform_real_distribution<double> z(0.0, 2500.0);
  Eigen::Quaterniond q(gauss(rng), gauss(rng), gauss(rng), gauss(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(xy(rng), xy(rng), z(rng)));
}

// The ring of test cameras with the simulated studio's lens (f = 1150 px, k1 = -0.2,
// k2 = 0.07 on a 2048 x 1088 sensor).
std::vector<CameraModel> StudioRig(int n) {
  std::vector<CameraModel> cameras = RingRig(n);
  for (CameraModel& camera : cameras) {
    Intrinsics intrinsics = camera.intrinsics();
    intrinsics.fx = intrinsics.fy = 1150.0;
    intrinsics.distortion = {-0.2, 0.07, 0.0, 0.0, 0.0};
    camera.set_intrinsics(intrinsics);
  }
  return cameras;
}

Centroid MakeCentroid(const Eigen::Vector2d& pixel, double area_px = 20.0) {
  Centroid c;
  c.x_px = pixel.x();
  c.y_px = pixel.y();
  c.area_px = static_cast<float>(area_px);
  c.peak = 200.0f;
  c.roundness = 0.95f;
  return c;
}

// One camera's image of the wand: the true marker pixels plus centroid noise.
struct WandImage {
  std::vector<Eigen::Vector2d> pixels_px;  // Target order, noise included.
  std::vector<double> areas_px;            // Blob areas: a disc blurred by ~0.5 px, +-25 %.
  bool all_in_view = true;
  double length_px = 0.0;  // Linear: end to end; T-wand: the shorter of cross bar and stem.
  // T-wand: image angle between cross bar and stem (deg); 90 for a linear wand.
  double stem_angle_deg = 90.0;
};

WandImage ProjectWand(const CameraModel& camera, const CalibrationTarget& wand,
                      const Rigid3d& world_from_wand, std::mt19937& rng, double noise_px) {
  std::normal_distribution<double> noise(0.0, noise_px);
  std::uniform_real_distribution<double> area_factor(0.8, 1.25);
  WandImage image;
  for (const TargetMarker& marker : wand.markers) {
    const Eigen::Vector3d in_world = world_from_wand * marker.position_in_target_mm;
    const double depth_mm = (camera.cam_from_world() * in_world).z();
    const double diameter_px = camera.intrinsics().fx * wand.marker_diameter_mm / depth_mm + 1.0;
    image.areas_px.push_back(std::numbers::pi / 4 * diameter_px * diameter_px * area_factor(rng));
    const auto pixel = camera.ProjectFromWorld(in_world);
    if (!pixel || !camera.InImage(*pixel, 3.0)) {
      image.all_in_view = false;
      image.pixels_px.push_back(Eigen::Vector2d::Zero());
      continue;
    }
    image.pixels_px.push_back(*pixel + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  const auto& p = image.pixels_px;
  if (wand.IsLinear()) {
    image.length_px = (p.back() - p.front()).norm();
  } else {
    const Eigen::Vector2d bar = p[2] - p[0];
    const Eigen::Vector2d stem = p[4] - p[1];
    image.length_px = std::min(bar.norm(), stem.norm());
    image.stem_angle_deg =
        std::asin(std::min(
            1.0, std::abs(bar.x() * stem.y() - bar.y() * stem.x()) / (bar.norm() * stem.norm()))) *
        180.0 / std::numbers::pi;
  }
  return image;
}

void AddStrays(const CameraModel& camera, int count, std::mt19937& rng,
               std::vector<Centroid>* centroids) {
  std::uniform_real_distribution<double> x(0.0, camera.intrinsics().width - 1.0);
  std::uniform_real_distribution<double> y(0.0, camera.intrinsics().height - 1.0);
  std::uniform_real_distribution<double> area(3.0, 60.0);
  for (int i = 0; i < count; ++i) centroids->push_back(MakeCentroid({x(rng), y(rng)}, area(rng)));
}

// Wand centroids and strays in random order (detection must not depend on the order).
std::vector<Centroid> Shuffled(std::vector<Centroid> centroids, std::mt19937& rng) {
  std::shuffle(centroids.begin(), centroids.end(), rng);
  return centroids;
}

bool SamePixels(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if ((a[i] - b[i]).norm() > 1e-9) return false;
  }
  return true;
}

struct RateStudy {
  int views = 0;                   // Camera views studied.
  int eligible = 0;                // All markers in view, image length above min_length_px.
  int correct = 0;                 // Eligible and identified in the right order.
  int wrong = 0;                   // Eligible, and identified with a wrong assignment.
  int wrong_short = 0;             // In view but too short to be eligible; a wrong view found.
  int wrong_partial = 0;           // A marker out of view, and a wrong view found.
  int found_other = 0;             // Found although not eligible (correctly).
  double max_bend_fraction = 0.0;  // Largest inner-marker distance from its bar's end line.
  int AllWrong() const { return wrong + wrong_short + wrong_partial; }
};

// Distance of `p` from the line through a and b, as a fraction of |b - a|.
double BendFraction(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = b - a;
  const Eigen::Vector2d v = p - a;
  return std::abs(d.x() * v.y() - d.y() * v.x()) / d.squaredNorm();
}

RateStudy StudyRandomPoses(const CalibrationTarget& wand, int num_poses, int strays,
                           uint32_t seed) {
  const std::vector<CameraModel> cameras = StudioRig(8);
  const WandDetectOptions options;
  const WandDetector detector(wand, options);
  EXPECT_TRUE(detector.Check().ok()) << detector.Check().message();
  std::mt19937 rng(seed);
  RateStudy study;
  std::vector<Eigen::Vector2d> found;
  for (int pose = 0; pose < num_poses; ++pose) {
    const Rigid3d world_from_wand = RandomWandPose(rng);
    for (const CameraModel& camera : cameras) {
      const WandImage image = ProjectWand(camera, wand, world_from_wand, rng, 0.05);
      std::vector<Centroid> centroids;
      for (size_t m = 0; m < image.pixels_px.size(); ++m) {
        if (camera.InImage(image.pixels_px[m], 3.0)) {
          centroids.push_back(MakeCentroid(image.pixels_px[m], image.areas_px[m]));
        }
      }
      AddStrays(camera, strays, rng, &centroids);
      const bool ok = detector.FindInCamera(Shuffled(centroids, rng), &found);
      // A T seen within 5 deg of edge-on has its five markers nearly on one line, partly on
      // top of each other (merged blobs in a real image): not identifiable.
      const bool eligible = image.all_in_view && image.length_px > options.min_length_px &&
                            image.stem_angle_deg >= 5.0;
      if (eligible) {
        ++study.eligible;
        const auto& p = image.pixels_px;
        if (wand.IsLinear()) {
          study.max_bend_fraction =
              std::max(study.max_bend_fraction, BendFraction(p[0], p[2], p[1]));
        } else {
          study.max_bend_fraction =
              std::max({study.max_bend_fraction, BendFraction(p[0], p[2], p[1]),
                        BendFraction(p[1], p[4], p[3])});
        }
      }
      ++study.views;
      if (!ok) continue;
      if (!image.all_in_view) {
        ++study.wrong_partial;
      } else if (!SamePixels(found, image.pixels_px)) {
        ++(eligible ? study.wrong : study.wrong_short);
      } else if (eligible) {
        ++study.correct;
      } else {
        ++study.found_other;
      }
    }
  }
  return study;
}

void PrintStudy(const char* what, const RateStudy& s) {
  std::cout << what << ": " << s.views << " views, eligible " << s.eligible << ", correct "
            << s.correct << " (" << 100.0 * s.correct / std::max(1, s.eligible) << " %), wrong "
            << s.wrong << ", wrong with the wand too short " << s.wrong_short
            << ", wrong with a marker out of view " << s.wrong_partial << ", found although short "
            << s.found_other << ", largest bend " << 100.0 * s.max_bend_fraction
            << " % of the length\n";
}

TEST(WandDetector, LinearWandIdentifiedInOrderAtRandomPoses) {
  const RateStudy s = StudyRandomPoses(LoadTarget("wand500"), 2000, 0, 1);
  PrintStudy("wand500, no strays", s);
  ASSERT_GT(s.eligible, 5000);
  EXPECT_GT(s.correct, 0.99 * s.eligible);
  EXPECT_EQ(s.AllWrong(), 0);
  // The line tolerance (1 % of the length on top of 1.5 px) covers the lens's bending.
  EXPECT_LT(s.max_bend_fraction, 0.75 * WandDetectOptions{}.max_line_distance_fraction);
}

TEST(WandDetector, LinearWandAmongStraysIsFoundAndNotConfused) {
  // Three strays per camera, as the simulated studio has before masking: no wrong view at
  // all, including views where the wand is partly out of view or too short.
  const RateStudy s = StudyRandomPoses(LoadTarget("wand500"), 1500, 3, 2);
  PrintStudy("wand500, 3 strays", s);
  EXPECT_GT(s.correct, 0.97 * s.eligible);
  EXPECT_EQ(s.AllWrong(), 0);
  // Twelve strays and noise blobs: a fully visible wand is never wrong (a chance stray triple
  // beside it makes the view ambiguous, so it is refused); with the wand partly out of view or
  // too short, a chance triple of strays and wand markers is occasionally taken for it.
  const RateStudy cluttered = StudyRandomPoses(LoadTarget("wand500"), 1000, 12, 3);
  PrintStudy("wand500, 12 strays", cluttered);
  EXPECT_GT(cluttered.correct, 0.85 * cluttered.eligible);
  EXPECT_EQ(cluttered.wrong, 0);
  EXPECT_LT(cluttered.AllWrong(), 0.005 * cluttered.views);
}

TEST(WandDetector, TWandIdentifiedInOrderAtRandomPoses) {
  const RateStudy s = StudyRandomPoses(LoadTarget("twand5"), 2000, 0, 4);
  PrintStudy("twand5, no strays", s);
  ASSERT_GT(s.eligible, 5000);
  EXPECT_GT(s.correct, 0.99 * s.eligible);
  EXPECT_EQ(s.AllWrong(), 0);
  const RateStudy strays = StudyRandomPoses(LoadTarget("twand5"), 1500, 5, 5);
  PrintStudy("twand5, 5 strays", strays);
  EXPECT_GT(strays.correct, 0.95 * strays.eligible);
  EXPECT_EQ(strays.wrong, 0);
  EXPECT_LT(strays.AllWrong(), 0.002 * strays.views);
}

TEST(WandDetector, StraysAloneRarelyLookLikeAWand) {
  // A chance triple of strays on a line at the wand's ratio, with plausible blob sizes, is a
  // wand as far as one image can tell. Measured rates bound it: low for the few strays a
  // studio has (static masks remove most of them), high only for a 3-marker wand among 20
  // blobs, which the wand solve's robust loss has to absorb; the T-wand's five markers are a
  // far stronger signature.
  struct Case {
    const char* wand;
    int strays;
    double max_false_rate;
  };
  const Case cases[] = {{"wand500", 5, 0.01},  {"wand500", 10, 0.05}, {"wand500", 20, 0.25},
                        {"twand5", 5, 0.0005}, {"twand5", 10, 0.002}, {"twand5", 20, 0.005}};
  const std::vector<CameraModel> cameras = StudioRig(1);
  std::vector<Eigen::Vector2d> found;
  for (const Case& c : cases) {
    const WandDetector detector(LoadTarget(c.wand), WandDetectOptions{});
    std::mt19937 rng(100 + c.strays);
    int false_views = 0;
    const int trials = 4000;
    for (int t = 0; t < trials; ++t) {
      std::vector<Centroid> centroids;
      AddStrays(cameras[0], c.strays, rng, &centroids);
      false_views += detector.FindInCamera(centroids, &found) ? 1 : 0;
    }
    std::cout << c.wand << ", " << c.strays << " random strays and no wand: " << false_views
              << " false views in " << trials << "\n";
    EXPECT_LE(false_views, c.max_false_rate * trials) << c.wand << " with " << c.strays;
  }
}

// A clean, long view of wand500 in camera 0 of the ring, for the fault tests below.
struct CleanView {
  CameraModel camera;
  std::vector<Eigen::Vector2d> pixels_px;
  std::vector<Centroid> centroids;
};

CleanView LinearCleanView(const CalibrationTarget& wand) {
  CleanView view;
  view.camera = StudioRig(1)[0];
  // Across the view, 1 m in front of the volume centre, tilted a little.
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(1.7, Eigen::Vector3d::UnitZ()));
  const Rigid3d world_from_wand(q, Eigen::Vector3d(1000, 200, 1000));
  std::mt19937 rng(9);
  const WandImage image = ProjectWand(view.camera, wand, world_from_wand, rng, 0.0);
  EXPECT_TRUE(image.all_in_view);
  EXPECT_GT(image.length_px, 150.0);
  view.pixels_px = image.pixels_px;
  for (size_t m = 0; m < image.pixels_px.size(); ++m) {
    view.centroids.push_back(MakeCentroid(image.pixels_px[m], image.areas_px[m]));
  }
  AddStrays(view.camera, 3, rng, &view.centroids);
  return view;
}

TEST(WandDetector, CleanViewIsFound) {
  const CalibrationTarget wand = LoadTarget("wand500");
  const CleanView view = LinearCleanView(wand);
  const WandDetector detector(wand, {});
  std::vector<Eigen::Vector2d> found;
  ASSERT_TRUE(detector.FindInCamera(view.centroids, &found));
  EXPECT_TRUE(SamePixels(found, view.pixels_px));
}

TEST(WandDetector, StrayOnTheWandLineGivesNoViewRatherThanAWrongOne) {
  const CalibrationTarget wand = LoadTarget("wand500");
  const CleanView view = LinearCleanView(wand);
  const WandDetector detector(wand, {});
  const Eigen::Vector2d a = view.pixels_px[0];
  const Eigen::Vector2d b = view.pixels_px[2];
  const Eigen::Vector2d normal = Eigen::Vector2d(-(b - a).y(), (b - a).x()).normalized();
  std::vector<Eigen::Vector2d> found;
  // Between the ends: which blob is the middle marker is no longer certain.
  for (double t : {0.1, 0.25, 0.35, 0.45, 0.55, 0.7, 0.9}) {
    std::vector<Centroid> centroids = view.centroids;
    centroids.push_back(MakeCentroid(a + t * (b - a) + 0.5 * normal));
    EXPECT_FALSE(detector.FindInCamera(centroids, &found)) << "stray at " << t;
  }
  // Beyond the ends: the wand may still be found, but never with the stray in it.
  for (double t : {-0.8, -0.3, 1.2, 1.5, 1.7}) {
    std::vector<Centroid> centroids = view.centroids;
    centroids.push_back(MakeCentroid(a + t * (b - a)));
    if (detector.FindInCamera(centroids, &found)) {
      EXPECT_TRUE(SamePixels(found, view.pixels_px)) << "stray at " << t;
    }
  }
}

TEST(WandDetector, MissingMarkerGivesNoView) {
  const CalibrationTarget wand = LoadTarget("wand500");
  const CleanView view = LinearCleanView(wand);
  const WandDetector detector(wand, {});
  std::vector<Eigen::Vector2d> found;
  for (size_t missing = 0; missing < 3; ++missing) {
    std::vector<Centroid> centroids = view.centroids;
    centroids.erase(centroids.begin() + static_cast<std::ptrdiff_t>(missing));
    EXPECT_FALSE(detector.FindInCamera(centroids, &found)) << "marker " << missing << " missing";
  }
}

TEST(WandDetector, MergedOrCutCentroidsAreIgnored) {
  const CalibrationTarget wand = LoadTarget("wand500");
  const CleanView view = LinearCleanView(wand);
  const WandDetector detector(wand, {});
  std::vector<Eigen::Vector2d> found;
  // A wand marker merged with something, or cut by the border: its centre is biased, so the
  // wand is not seen.
  for (CentroidQuality quality : {CentroidQuality::kMerged, CentroidQuality::kTouchesEdge}) {
    std::vector<Centroid> centroids = view.centroids;
    centroids[1].quality = quality;
    EXPECT_FALSE(detector.FindInCamera(centroids, &found));
  }
  // A merged blob on the wand line is not a centroid to reckon with.
  std::vector<Centroid> centroids = view.centroids;
  Centroid merged = MakeCentroid(0.5 * (view.pixels_px[0] + view.pixels_px[1]));
  merged.quality = CentroidQuality::kMerged;
  centroids.push_back(merged);
  ASSERT_TRUE(detector.FindInCamera(centroids, &found));
  EXPECT_TRUE(SamePixels(found, view.pixels_px));
}

TEST(WandDetector, SaturatedCentroidsAreUsedOnlyWhenAllowed) {
  const CalibrationTarget wand = LoadTarget("wand500");
  CleanView view = LinearCleanView(wand);
  view.centroids[2].quality = CentroidQuality::kSaturated;
  std::vector<Eigen::Vector2d> found;
  EXPECT_TRUE(WandDetector(wand, {}).FindInCamera(view.centroids, &found));
  WandDetectOptions options;
  options.use_saturated = false;
  EXPECT_FALSE(WandDetector(wand, options).FindInCamera(view.centroids, &found));
}

TEST(WandDetector, ABodyInViewIsGivenUpOn) {
  const CalibrationTarget wand = LoadTarget("wand500");
  CleanView view = LinearCleanView(wand);
  std::mt19937 rng(3);
  AddStrays(view.camera, 300, rng, &view.centroids);
  std::vector<Eigen::Vector2d> found;
  EXPECT_FALSE(WandDetector(wand, {}).FindInCamera(view.centroids, &found));
}

TEST(WandDetector, TWandFaults) {
  const CalibrationTarget wand = LoadTarget("twand5");
  const CameraModel camera = StudioRig(1)[0];
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(1.4, Eigen::Vector3d::UnitZ()));
  const Rigid3d world_from_wand(q, Eigen::Vector3d(800, -100, 1100));
  std::mt19937 rng(4);
  const WandImage image = ProjectWand(camera, wand, world_from_wand, rng, 0.0);
  ASSERT_TRUE(image.all_in_view);
  ASSERT_GT(image.length_px, 60.0);
  std::vector<Centroid> centroids;
  for (size_t m = 0; m < image.pixels_px.size(); ++m) {
    centroids.push_back(MakeCentroid(image.pixels_px[m], image.areas_px[m]));
  }
  AddStrays(camera, 3, rng, &centroids);
  const WandDetector detector(wand, {});
  ASSERT_TRUE(detector.Check().ok()) << detector.Check().message();
  std::vector<Eigen::Vector2d> found;
  ASSERT_TRUE(detector.FindInCamera(centroids, &found));
  EXPECT_TRUE(SamePixels(found, image.pixels_px));
  // Any marker missing: no view.
  for (size_t missing = 0; missing < 5; ++missing) {
    std::vector<Centroid> fewer = centroids;
    fewer.erase(fewer.begin() + static_cast<std::ptrdiff_t>(missing));
    EXPECT_FALSE(detector.FindInCamera(fewer, &found)) << wand.markers[missing].name;
  }
  // A stray on the cross bar or on the stem: no view.
  const auto& p = image.pixels_px;
  for (const auto& [from, to] : {std::pair{0, 1}, std::pair{1, 2}, std::pair{3, 4}}) {
    std::vector<Centroid> more = centroids;
    more.push_back(MakeCentroid(0.5 * (p[from] + p[to])));
    EXPECT_FALSE(detector.FindInCamera(more, &found)) << "stray between " << from << " and " << to;
  }
  // A merged stem marker: no view.
  std::vector<Centroid> merged = centroids;
  merged[4].quality = CentroidQuality::kMerged;
  EXPECT_FALSE(detector.FindInCamera(merged, &found));
}

TEST(WandDetector, FromFrameSetGivesOneViewPerCameraThatSeesTheWand) {
  const CalibrationTarget wand = LoadTarget("wand500");
  const CleanView view = LinearCleanView(wand);
  FrameSet2D set;
  set.index = 42;
  set.rig_time_ns = 123456789;
  set.cameras.resize(4);
  set.cameras[0].present = true;
  set.cameras[0].centroids = view.centroids;
  set.cameras[1].present = false;  // Dropped frame: its centroids are not looked at.
  set.cameras[1].centroids = view.centroids;
  set.cameras[2].present = true;  // Strays only.
  set.cameras[2].centroids.assign(view.centroids.begin() + 3, view.centroids.end());
  set.cameras[3].present = true;
  set.cameras[3].centroids = view.centroids;
  const WandSample sample = WandDetector(wand, {}).FromFrameSet(set);
  EXPECT_EQ(sample.frame_index, 42);
  EXPECT_EQ(sample.rig_time_ns, 123456789);
  ASSERT_EQ(sample.views.size(), 2u);
  EXPECT_EQ(sample.views[0].camera, 0);
  EXPECT_EQ(sample.views[1].camera, 3);
  EXPECT_TRUE(SamePixels(sample.views[1].pixels_px, view.pixels_px));
}

TEST(WandDetector, CheckRejectsUnusableWandsAndOptions) {
  CalibrationTarget symmetric = LoadTarget("wand500");
  symmetric.name = "centred";
  symmetric.markers[1].position_in_target_mm.x() = 240.0;
  const WandDetector centred(symmetric, {});
  EXPECT_FALSE(centred.Check().ok());
  EXPECT_THAT(centred.Check().message(), HasSubstr("symmetric"));
  std::vector<Eigen::Vector2d> found;
  EXPECT_FALSE(centred.FindInCamera(LinearCleanView(LoadTarget("wand500")).centroids, &found));

  WandDetectOptions loose;
  loose.ratio_tolerance = 0.12;  // Above |1 - 2 * 0.4| / 2: the ends could be swapped.
  EXPECT_FALSE(WandDetector(LoadTarget("wand500"), loose).Check().ok());

  const WandDetector floor(LoadTarget("lframe4"), {});
  EXPECT_THAT(floor.Check().message(), HasSubstr("not a wand"));

  WandDetectOptions bad;
  bad.min_length_px = -1;
  EXPECT_THAT(bad.Check().message(), HasSubstr("min_length_px"));
  bad = {};
  bad.max_centroids = 1000;
  EXPECT_THAT(bad.Check().message(), HasSubstr("max_centroids"));
  EXPECT_TRUE(WandDetectOptions{}.Check().ok());
}

}  // namespace
}  // namespace mocap::triangulation
