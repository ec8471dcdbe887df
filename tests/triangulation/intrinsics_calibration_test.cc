// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/intrinsics_calibration: chessboards rendered through a known lens
// (Brown–Conrady, k1 -0.2, k2 0.07) in 15 poses, recovered against that truth.
#include "triangulation/intrinsics_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/temp_dir.h"
#include "core/camera.h"

namespace mocap::triangulation {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr int kWidth = 800;
constexpr int kHeight = 600;

Intrinsics TrueLens() {
  Intrinsics k;
  k.width = kWidth;
  k.height = kHeight;
  k.fx = 720.0;
  k.fy = 716.0;
  // Off the image centre on purpose: a half-pixel convention error would show in cx, cy.
  k.cx = 411.3;
  k.cy = 292.6;
  k.distortion.k1 = -0.2;
  k.distortion.k2 = 0.07;
  return k;
}

ChessboardOptions Board() {
  ChessboardOptions options;  // 9 x 6 inner corners of 25 mm squares.
  return options;
}

struct BoardPose {
  Eigen::Matrix3d cam_from_board_rotation;
  Eigen::Vector3d cam_from_board_translation_mm;
};

// Undistorted normalized coordinates of every pixel centre (the ray through it), computed once:
// the inverse of the lens model, iterated to 1e-6 px by CameraModel.
const std::vector<Eigen::Vector2d>& RayMap() {
  static const std::vector<Eigen::Vector2d> map = [] {
    const CameraModel camera("truth", TrueLens(), Rigid3d());
    std::vector<Eigen::Vector2d> rays(static_cast<size_t>(kWidth) * kHeight);
    for (int v = 0; v < kHeight; ++v) {
      for (int u = 0; u < kWidth; ++u) {
        auto n = camera.NormalizedFromPixel(Eigen::Vector2d(u, v));
        rays[static_cast<size_t>(v) * kWidth + u] = n.value_or(Eigen::Vector2d(1e3, 1e3));
      }
    }
    return rays;
  }();
  return map;
}

// Linear ramp of a box-filtered step: the fraction of a pixel footprint of half width `w` on
// the positive side of an edge at signed distance `d`, mapped to -1..1.
double Ramp(double d, double w) { return std::clamp(d / w, -1.0, 1.0); }

// Renders the board (squares in [-s, 9s] x [-s, 6s] mm, a white margin of one square, grey
// background) as the true camera sees it. Each pixel takes the board point its ray hits and is
// anti-aliased with the pixel footprint on the board (from neighbouring rays), so the edges are
// symmetric and the corners unbiased. Pixel (u, v) samples the point at (u, v) in our
// convention (origin at the centre of the top-left pixel).
cv::Mat RenderBoard(const BoardPose& pose, uint64_t noise_seed) {
  const double s = Board().square_mm;
  const int cols = Board().inner_cols;
  const int rows = Board().inner_rows;
  // Board plane (X, Y, 0) to normalized image: n ~ [r1 r2 t] (X, Y, 1).
  Eigen::Matrix3d h;
  h.col(0) = pose.cam_from_board_rotation.col(0);
  h.col(1) = pose.cam_from_board_rotation.col(1);
  h.col(2) = pose.cam_from_board_translation_mm;
  const Eigen::Matrix3d board_from_image = h.inverse();
  const auto& rays = RayMap();
  std::vector<Eigen::Vector2d> board(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector3d p = board_from_image * rays[i].homogeneous();
    board[i] = p.hnormalized();
  }
  std::mt19937_64 rng(noise_seed);
  std::normal_distribution<double> noise(0.0, 1.5);
  cv::Mat image(kHeight, kWidth, CV_8UC1);
  auto at = [&](int u, int v) {
    u = std::clamp(u, 0, kWidth - 1);
    v = std::clamp(v, 0, kHeight - 1);
    return board[static_cast<size_t>(v) * kWidth + u];
  };
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const Eigen::Vector2d b = at(u, v);
      // Half the extent of the pixel square on the board, per board axis.
      const Eigen::Vector2d du = 0.5 * (at(u + 1, v) - at(u - 1, v));
      const Eigen::Vector2d dv = 0.5 * (at(u, v + 1) - at(u, v - 1));
      const double wx = std::max(1e-6, 0.5 * (std::abs(du.x()) + std::abs(dv.x())));
      const double wy = std::max(1e-6, 0.5 * (std::abs(du.y()) + std::abs(dv.y())));
      // Checker: the product of two square waves, each smoothed over the footprint.
      const double qx = b.x() / s, qy = b.y() / s;
      const double ex = (qx - std::round(qx)) * s;  // Signed distance to the nearest edge (mm).
      const double ey = (qy - std::round(qy)) * s;
      const double sx = (static_cast<int64_t>(std::floor(qx)) % 2 == 0) ? 1.0 : -1.0;
      const double sy = (static_cast<int64_t>(std::floor(qy)) % 2 == 0) ? 1.0 : -1.0;
      const double checker = (sx * Ramp(std::abs(ex), wx)) * (sy * Ramp(std::abs(ey), wy));
      // Inside the squares (weight 1) or on the white margin, then on the paper or beyond.
      auto inside = [](double value, double low, double high, double w) {
        return std::min(0.5 + 0.5 * Ramp(value - low, w), 0.5 + 0.5 * Ramp(high - value, w));
      };
      const double in_squares = inside(b.x(), -s, cols * s, wx) * inside(b.y(), -s, rows * s, wy);
      const double on_paper =
          inside(b.x(), -2 * s, (cols + 1) * s, wx) * inside(b.y(), -2 * s, (rows + 1) * s, wy);
      const double paper = in_squares * checker + (1.0 - in_squares) * 1.0;
      const double value = on_paper * paper + (1.0 - on_paper) * -0.4;
      const double grey = 125.0 + 95.0 * value + noise(rng);
      image.at<uint8_t>(v, u) = static_cast<uint8_t>(std::clamp(std::lround(grey), 0L, 255L));
    }
  }
  return image;
}

Eigen::Vector2d TruePixel(const BoardPose& pose, const Eigen::Vector3d& point_in_board) {
  const CameraModel camera("truth", TrueLens(), Rigid3d());
  const Eigen::Vector3d point_in_cam =
      pose.cam_from_board_rotation * point_in_board + pose.cam_from_board_translation_mm;
  return *camera.ProjectFromCam(point_in_cam);
}

// 15 poses: the board centre on a 5 x 3 grid over the image (corners included, where the
// distortion is strongest), tilted 15-40 degrees about both axes, 450-650 mm away, the whole
// board (with its margin) in view.
const std::vector<BoardPose>& Poses() {
  static const std::vector<BoardPose> poses = [] {
    const double s = Board().square_mm;
    const int cols = Board().inner_cols;
    const int rows = Board().inner_rows;
    const Eigen::Vector3d board_centre((cols - 1) * s / 2, (rows - 1) * s / 2, 0.0);
    const CameraModel camera("truth", TrueLens(), Rigid3d());
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> tilt(15.0, 40.0), spin(-15.0, 15.0), depth(450.0, 650.0);
    auto sign = [&] { return rng() % 2 == 0 ? 1.0 : -1.0; };
    std::vector<BoardPose> result;
    for (int gy = 0; gy < 3; ++gy) {
      for (int gx = 0; gx < 5; ++gx) {
        const double deg = std::numbers::pi / 180.0;
        BoardPose pose;
        pose.cam_from_board_rotation =
            (Eigen::AngleAxisd(spin(rng) * deg, Eigen::Vector3d::UnitZ()) *
             Eigen::AngleAxisd(sign() * tilt(rng) * deg, Eigen::Vector3d::UnitY()) *
             Eigen::AngleAxisd(sign() * tilt(rng) * deg, Eigen::Vector3d::UnitX()))
                .toRotationMatrix();
        double fx = 0.12 + 0.19 * gx, fy = 0.15 + 0.35 * gy;  // Target, fraction of the image.
        double z = depth(rng);
        for (int attempt = 0; attempt < 100; ++attempt) {
          const Eigen::Vector2d target((fx * kWidth), (fy * kHeight));
          const Eigen::Vector2d n = *camera.NormalizedFromPixel(target);
          pose.cam_from_board_translation_mm =
              z * n.homogeneous() - pose.cam_from_board_rotation * board_centre;
          bool in_view = true;
          for (double x : {-2 * s, (cols + 1) * s}) {
            for (double y : {-2 * s, (rows + 1) * s}) {
              const Eigen::Vector3d p = pose.cam_from_board_rotation * Eigen::Vector3d(x, y, 0) +
                                        pose.cam_from_board_translation_mm;
              auto pixel = camera.ProjectFromCam(p);
              in_view = in_view && pixel && camera.InImage(*pixel, 4.0);
            }
          }
          if (in_view) break;
          // Pull the board towards the centre and back a little until it fits.
          fx = 0.5 + 0.9 * (fx - 0.5);
          fy = 0.5 + 0.9 * (fy - 0.5);
          z *= 1.02;
        }
        result.push_back(pose);
      }
    }
    return result;
  }();
  return poses;
}

const std::vector<cv::Mat>& BoardImages() {
  static const std::vector<cv::Mat> images = [] {
    std::vector<cv::Mat> result;
    for (size_t i = 0; i < Poses().size(); ++i) result.push_back(RenderBoard(Poses()[i], 100 + i));
    return result;
  }();
  return images;
}

// An image without a board: a smooth gradient with noise.
cv::Mat BlankImage(int width = kWidth, int height = kHeight) {
  cv::Mat image(height, width, CV_8UC1);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> noise(0.0, 3.0);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const double grey = 60.0 + 80.0 * u / width + 40.0 * v / height + noise(rng);
      image.at<uint8_t>(v, u) = static_cast<uint8_t>(std::clamp(grey, 0.0, 255.0));
    }
  }
  return image;
}

ImageView ViewOf(const cv::Mat& image) {
  ImageView view;
  view.data = image.data;
  view.width = image.cols;
  view.height = image.rows;
  view.stride_bytes = static_cast<int>(image.step[0]);
  view.format = image.depth() == CV_16U ? PixelFormat::kMono16 : PixelFormat::kMono8;
  return view;
}

std::string BoardName(size_t i) {
  char name[32];
  std::snprintf(name, sizeof(name), "board_%02zu.png", i);
  return name;
}

std::vector<NamedImage> NamedBoards() {
  std::vector<NamedImage> named;
  for (size_t i = 0; i < BoardImages().size(); ++i) {
    named.push_back({BoardName(i), ViewOf(BoardImages()[i])});
  }
  return named;
}

void ExpectTrueLens(const IntrinsicsResult& result) {
  const Intrinsics truth = TrueLens();
  const Intrinsics& k = result.intrinsics;
  EXPECT_EQ(k.width, kWidth);
  EXPECT_EQ(k.height, kHeight);
  EXPECT_NEAR(k.fx, truth.fx, 0.003 * truth.fx);
  EXPECT_NEAR(k.fy, truth.fy, 0.003 * truth.fy);
  EXPECT_NEAR(k.cx, truth.cx, 2.0);
  EXPECT_NEAR(k.cy, truth.cy, 2.0);
  EXPECT_NEAR(k.distortion.k1, truth.distortion.k1, 0.01);
  std::printf(
      "[ figures  ] intrinsics: %d/%d boards, RMS %.4f px; fx %.3f (truth %.1f, %+.4f %%), "
      "fy %.3f (truth %.1f, %+.4f %%), cx %.3f (truth %.1f), cy %.3f (truth %.1f), "
      "k1 %.5f (truth -0.2), k2 %.5f (truth 0.07), p1 %.2g p2 %.2g k3 %.2g\n",
      result.images_used, result.images_total, result.reprojection_rms_px, k.fx, truth.fx,
      100.0 * (k.fx - truth.fx) / truth.fx, k.fy, truth.fy, 100.0 * (k.fy - truth.fy) / truth.fy,
      k.cx, truth.cx, k.cy, truth.cy, k.distortion.k1, k.distortion.k2, k.distortion.p1,
      k.distortion.p2, k.distortion.k3);
}

TEST(Intrinsics, RecoversTheTrueLensFromRenderedBoards) {
  auto result = CalibrateIntrinsics(NamedBoards(), Board());
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_EQ(result->images_total, 15);
  EXPECT_EQ(result->images_used, 15);
  EXPECT_TRUE(result->skipped.empty());
  EXPECT_EQ(result->used.front(), "board_00.png");
  ASSERT_EQ(result->per_image_rms_px.size(), 15u);
  EXPECT_LT(result->reprojection_rms_px, 0.2);
  for (double rms : result->per_image_rms_px) EXPECT_LT(rms, 0.3);
  ExpectTrueLens(*result);
  // Tangential terms and k3 are held at 0 unless asked for.
  EXPECT_EQ(result->intrinsics.distortion.p1, 0.0);
  EXPECT_EQ(result->intrinsics.distortion.p2, 0.0);
  EXPECT_EQ(result->intrinsics.distortion.k3, 0.0);
  EXPECT_EQ(result->std_dev.distortion.p1, 0.0);
  // The uncertainty OpenCV reports is consistent with the actual error.
  EXPECT_GT(result->std_dev.fx, 0.0);
  EXPECT_LT(std::abs(result->intrinsics.fx - TrueLens().fx), 6 * result->std_dev.fx + 0.5);
}

TEST(Intrinsics, RefinesTangentialAndK3WhenAsked) {
  ChessboardOptions options = Board();
  options.refine_tangential = true;
  options.refine_k3 = true;
  auto result = CalibrateIntrinsics(NamedBoards(), options);
  ASSERT_TRUE(result.ok()) << result.message();
  const Distortion& d = result->intrinsics.distortion;
  EXPECT_NE(d.p1, 0.0);  // Solved (true value 0: it comes out near it).
  EXPECT_NE(d.k3, 0.0);
  EXPECT_NEAR(d.p1, 0.0, 2e-3);
  EXPECT_NEAR(d.p2, 0.0, 2e-3);
  EXPECT_GT(result->std_dev.distortion.k3, 0.0);
  EXPECT_NEAR(result->intrinsics.fx, TrueLens().fx, 0.003 * TrueLens().fx);
  EXPECT_NEAR(result->intrinsics.cx, TrueLens().cx, 2.0);
}

// The corners come out in our pixel convention (origin at the centre of the top-left pixel):
// compared with the true projections, there is no half-pixel (or any) offset.
TEST(Intrinsics, CornersUseOurPixelConvention) {
  const ChessboardOptions options = Board();
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double sum_squared = 0.0;
  int n = 0;
  for (size_t i = 0; i < Poses().size(); ++i) {
    auto corners = FindChessboardCorners(ViewOf(BoardImages()[i]), options);
    ASSERT_TRUE(corners.has_value()) << BoardName(i);
    ASSERT_EQ(corners->size(), 54u);
    // The finder may report a symmetric board from either end; match the nearer ordering.
    const Eigen::Vector2d first = TruePixel(Poses()[i], Eigen::Vector3d::Zero());
    const bool reversed = ((*corners)[0] - first).norm() > ((*corners)[53] - first).norm();
    for (int row = 0; row < options.inner_rows; ++row) {
      for (int col = 0; col < options.inner_cols; ++col) {
        const int k = row * options.inner_cols + col;
        const Eigen::Vector2d found = (*corners)[static_cast<size_t>(reversed ? 53 - k : k)];
        const Eigen::Vector2d truth = TruePixel(
            Poses()[i], Eigen::Vector3d(col * options.square_mm, row * options.square_mm, 0));
        sum += found - truth;
        sum_squared += (found - truth).squaredNorm();
        ++n;
      }
    }
  }
  const Eigen::Vector2d mean = sum / n;
  const double rms = std::sqrt(sum_squared / n);
  std::printf(
      "[ figures  ] corners vs truth over %d corners: mean offset (%+.4f, %+.4f) px, "
      "RMS %.4f px\n",
      n, mean.x(), mean.y(), rms);
  EXPECT_LT(mean.norm(), 0.05);
  EXPECT_LT(rms, 0.15);
}

TEST(Intrinsics, ImageWithoutBoardIsSkippedAndNamed) {
  const cv::Mat blank = BlankImage();
  std::vector<NamedImage> images = NamedBoards();
  images.insert(images.begin() + 3, NamedImage{"empty_wall.png", ViewOf(blank)});
  auto result = CalibrateIntrinsics(images, Board());
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_EQ(result->images_total, 16);
  EXPECT_EQ(result->images_used, 15);
  EXPECT_THAT(result->skipped, ElementsAre("empty_wall.png"));
  EXPECT_EQ(result->used.size(), 15u);
  ExpectTrueLens(*result);
}

TEST(Intrinsics, TooFewBoardsIsAnError) {
  const cv::Mat blank = BlankImage();
  const std::vector<NamedImage> boards = NamedBoards();
  std::vector<NamedImage> images(boards.begin(), boards.begin() + 3);
  images.push_back({"blank_a.png", ViewOf(blank)});
  images.push_back({"blank_b.png", ViewOf(blank)});
  auto result = CalibrateIntrinsics(images, Board());  // min_images 5.
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.message(), HasSubstr("only 3 of 5 images"));
  EXPECT_THAT(result.message(), HasSubstr("blank_a.png, blank_b.png"));

  EXPECT_THAT(CalibrateIntrinsics({}, Board()).message(), HasSubstr("no images"));
}

TEST(Intrinsics, MismatchedImageSizesIsAnErrorNamingTheFile) {
  const cv::Mat small = BlankImage(640, 480);
  std::vector<NamedImage> images = NamedBoards();
  images.insert(images.begin() + 5, NamedImage{"other_camera.png", ViewOf(small)});
  auto result = CalibrateIntrinsics(images, Board());
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.message(), HasSubstr("other_camera.png"));
  EXPECT_THAT(result.message(), HasSubstr("640x480"));
  EXPECT_THAT(result.message(), HasSubstr("800x600"));
}

TEST(Intrinsics, Mono16ImagesCalibrateLikeMono8) {
  // 12-bit data in 16-bit words, as machine-vision cameras deliver it.
  std::vector<cv::Mat> wide(BoardImages().size());
  std::vector<NamedImage> images;
  for (size_t i = 0; i < wide.size(); ++i) {
    BoardImages()[i].convertTo(wide[i], CV_16U, 16.0);
    images.push_back({BoardName(i), ViewOf(wide[i])});
  }
  auto result = CalibrateIntrinsics(images, Board());
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_EQ(result->images_used, 15);
  ExpectTrueLens(*result);
}

TEST(Intrinsics, FolderOfPngsCalibrates) {
  test::TempDir dir;
  // 8-bit and 16-bit PNGs mixed, a frame without the board, and a file that is not an image.
  for (size_t i = 0; i < BoardImages().size(); ++i) {
    cv::Mat wide;
    if (i % 3 == 0) BoardImages()[i].convertTo(wide, CV_16U, 257.0);
    ASSERT_TRUE(cv::imwrite(dir.File(BoardName(i)), i % 3 == 0 ? wide : BoardImages()[i]));
  }
  ASSERT_TRUE(cv::imwrite(dir.File("board_07b.png"), BlankImage()));
  dir.Write("notes.txt", "not an image");
  auto result = CalibrateIntrinsicsFromFolder(dir.path().string(), Board());
  ASSERT_TRUE(result.ok()) << result.message();
  EXPECT_EQ(result->images_total, 16);
  EXPECT_THAT(result->skipped, ElementsAre("board_07b.png"));
  EXPECT_EQ(result->used.front(), "board_00.png");  // Sorted by name.
  EXPECT_EQ(result->used.back(), "board_14.png");
  ExpectTrueLens(*result);
}

TEST(Intrinsics, FolderErrorsNameTheFolderOrFile) {
  test::TempDir dir;
  const std::string missing = dir.File("missing");
  EXPECT_THAT(CalibrateIntrinsicsFromFolder(missing, Board()).message(), HasSubstr(missing));
  EXPECT_THAT(CalibrateIntrinsicsFromFolder(dir.path().string(), Board()).message(),
              HasSubstr("no PNG"));
  const std::string broken = dir.Write("broken.png", "this is not a PNG");
  auto result = CalibrateIntrinsicsFromFolder(dir.path().string(), Board());
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.message(), HasSubstr(broken));
}

TEST(Intrinsics, OptionsAreChecked) {
  ChessboardOptions options;
  options.inner_cols = 1;
  EXPECT_THAT(options.Check().message(), HasSubstr("inner_cols"));
  options = {};
  options.square_mm = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("square_mm"));
  options = {};
  options.min_images = 2;
  EXPECT_THAT(options.Check().message(), HasSubstr("min_images"));
  EXPECT_TRUE(ChessboardOptions().Check().ok());
  EXPECT_FALSE(CalibrateIntrinsics(NamedBoards(), options).ok());
}

}  // namespace
}  // namespace mocap::triangulation
