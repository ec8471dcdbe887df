// SPDX-License-Identifier: Apache-2.0
// Tests of the chessboard target: the true corners agree with OpenCV's corner finder on the
// rendered images, and the seeded board poses fill the view within the tilt limit.
#include "firmware_sim/chessboard.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware_sim/rig.h"

namespace mocap::sim {
namespace {

using ::testing::HasSubstr;

// A visible-light camera (1280 x 960) with a fairly strong barrel lens, somewhere in the world.
CameraModel Webcam() {
  Intrinsics k;
  k.width = 1280;
  k.height = 960;
  k.fx = 1010.0;
  k.fy = 1008.0;
  k.cx = 642.3;
  k.cy = 477.9;
  k.distortion = {-0.25, 0.09, 5e-4, -3e-4, 0.0};
  const Eigen::Quaterniond rotation(
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 1.0, -0.3).normalized()));
  return CameraModel("webcam", k, Rigid3d(rotation, Eigen::Vector3d(120.0, -40.0, 900.0)));
}

struct CornerAgreement {
  bool found = false;
  double max_px = 0.0, mean_px = 0.0;
  Eigen::Vector2d mean_offset_px = Eigen::Vector2d::Zero();  // Detected minus true.
};

// Renders the board and compares OpenCV's refined corners with the true ones (each detected
// corner against the nearest true corner, which must be a one-to-one match).
CornerAgreement CompareWithOpenCv(const CameraModel& camera, const Rigid3d& world_from_board,
                                  const Chessboard& board, uint64_t seed) {
  const int w = camera.intrinsics().width, h = camera.intrinsics().height;
  cv::Mat image(h, w, CV_8UC1);
  std::vector<Eigen::Vector2d> truth;
  const Status s = RenderChessboard(camera, world_from_board, board, ChessboardRenderOptions{},
                                    seed, image.data, static_cast<int>(image.step), &truth);
  EXPECT_TRUE(s.ok()) << s.message();
  CornerAgreement out;
  std::vector<cv::Point2f> corners;
  out.found =
      cv::findChessboardCorners(image, cv::Size(board.inner_cols, board.inner_rows), corners,
                                cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!out.found) return out;
  // A 15 x 15 window: the posed boards' squares are at least ~18 px wide.
  cv::cornerSubPix(image, corners, cv::Size(7, 7), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  EXPECT_EQ(corners.size(), truth.size());
  std::vector<int> used(truth.size(), 0);
  for (const cv::Point2f& corner : corners) {
    size_t best = 0;
    double best_d = 1e30;
    for (size_t i = 0; i < truth.size(); ++i) {
      const double d = (truth[i] - Eigen::Vector2d(corner.x, corner.y)).norm();
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    ++used[best];
    out.mean_offset_px +=
        (Eigen::Vector2d(corner.x, corner.y) - truth[best]) / static_cast<double>(corners.size());
    out.max_px = std::max(out.max_px, best_d);
    out.mean_px += best_d / static_cast<double>(corners.size());
  }
  EXPECT_TRUE(std::all_of(used.begin(), used.end(), [](int n) { return n == 1; }));
  return out;
}

TEST(Chessboard, TrueCornersAgreeWithOpenCvCornerFinder) {
  const Chessboard board;  // 9 x 6 inner corners, 25 mm squares.
  struct Case {
    CameraModel camera;
    int poses;
  };
  const std::vector<Case> cases = {{Webcam(), 5}, {MakeRig(RigOptions{})[2], 2}};
  for (const Case& c : cases) {
    const std::vector<Rigid3d> poses = MakeChessboardPoses(c.camera, board, c.poses, 7);
    ASSERT_EQ(poses.size(), static_cast<size_t>(c.poses));
    for (size_t p = 0; p < poses.size(); ++p) {
      const CornerAgreement a = CompareWithOpenCv(c.camera, poses[p], board, 100 + p);
      ASSERT_TRUE(a.found) << c.camera.name() << " pose " << p;
      std::printf("%s pose %zu: corner error mean %.4f px, max %.4f px, mean offset (%.4f, %.4f)\n",
                  c.camera.name().c_str(), p, a.mean_px, a.max_px, a.mean_offset_px.x(),
                  a.mean_offset_px.y());
      EXPECT_LT(a.max_px, 0.1) << c.camera.name() << " pose " << p;
    }
  }
}

TEST(Chessboard, PosesFillTheViewWithinTheTiltLimit) {
  const CameraModel camera = Webcam();
  const Chessboard board;
  const ChessboardPoseOptions options;
  const std::vector<Rigid3d> poses = MakeChessboardPoses(camera, board, 18, 3, options);
  ASSERT_EQ(poses.size(), 18u);
  const Intrinsics& k = camera.intrinsics();
  // Which of a 3 x 3 grid of image cells the inner corners reach; near and far boards.
  std::vector<int> cells(9, 0);
  double min_span = 1e9, max_span = 0, max_tilt = 0;
  for (const Rigid3d& world_from_board : poses) {
    const Rigid3d cam_from_board = camera.cam_from_world() * world_from_board;
    const double tilt_deg =
        std::acos(std::clamp((cam_from_board.rotation * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0)) *
        180.0 / M_PI;
    max_tilt = std::max(max_tilt, tilt_deg);
    EXPECT_LE(tilt_deg, options.max_tilt_deg + 1e-6);
    double lo = 1e9, hi = -1e9;
    for (int r = 0; r < board.inner_rows; ++r) {
      for (int c = 0; c < board.inner_cols; ++c) {
        const auto pixel = camera.ProjectFromCam(cam_from_board * board.CornerInBoard(c, r));
        ASSERT_TRUE(pixel.has_value());
        ASSERT_TRUE(camera.InImage(*pixel, options.margin_px));
        lo = std::min(lo, pixel->x());
        hi = std::max(hi, pixel->x());
        const int cx = std::clamp(static_cast<int>(3 * pixel->x() / k.width), 0, 2);
        const int cy = std::clamp(static_cast<int>(3 * pixel->y() / k.height), 0, 2);
        ++cells[static_cast<size_t>(cy * 3 + cx)];
      }
    }
    min_span = std::min(min_span, (hi - lo) / k.width);
    max_span = std::max(max_span, (hi - lo) / k.width);
  }
  std::printf("poses: corner span %.2f .. %.2f of the width, max tilt %.1f deg\n", min_span,
              max_span, max_tilt);
  for (size_t i = 0; i < cells.size(); ++i) EXPECT_GT(cells[i], 20) << "image cell " << i;
  EXPECT_GT(max_tilt, 30.0);
  EXPECT_LT(min_span, 0.3);
  EXPECT_GT(max_span, 0.4);
  // Deterministic from the seed, different across seeds.
  const std::vector<Rigid3d> again = MakeChessboardPoses(camera, board, 18, 3, options);
  const std::vector<Rigid3d> other = MakeChessboardPoses(camera, board, 18, 4, options);
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(poses[i].translation, again[i].translation);
    EXPECT_GT((poses[i].translation - other[i].translation).norm(), 1.0);
  }
}

TEST(Chessboard, RenderedSquaresHaveTheirLevelsAndNoiseIsSeeded) {
  const CameraModel camera = Webcam();
  const Chessboard board;
  const Rigid3d world_from_board = MakeChessboardPoses(camera, board, 1, 1)[0];
  const int w = 1280, h = 960;
  std::vector<uint8_t> a(static_cast<size_t>(w) * h), b(a.size()), c(a.size());
  std::vector<Eigen::Vector2d> corners;
  const ChessboardRenderOptions options;
  ASSERT_TRUE(
      RenderChessboard(camera, world_from_board, board, options, 5, a.data(), w, &corners).ok());
  ASSERT_TRUE(
      RenderChessboard(camera, world_from_board, board, options, 5, b.data(), w, nullptr).ok());
  ASSERT_TRUE(
      RenderChessboard(camera, world_from_board, board, options, 6, c.data(), w, nullptr).ok());
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // The middle of a square next to corner (0, 0): the one at +X +Y is white (the one at
  // -X -Y is black), found by projecting the square's centre independently.
  const Rigid3d cam_from_board = camera.cam_from_world() * world_from_board;
  const auto level_at = [&](double bx, double by) {
    const auto pixel = camera.ProjectFromCam(cam_from_board * Eigen::Vector3d(bx, by, 0));
    const int x = static_cast<int>(std::lround(pixel->x()));
    const int y = static_cast<int>(std::lround(pixel->y()));
    return static_cast<double>(a[static_cast<size_t>(y) * w + static_cast<size_t>(x)]);
  };
  const double s = board.square_mm;
  EXPECT_NEAR(level_at(-0.5 * s, -0.5 * s), options.black_level, 8.0);
  EXPECT_NEAR(level_at(0.5 * s, 0.5 * s), options.black_level, 8.0);
  EXPECT_NEAR(level_at(0.5 * s, -0.5 * s), options.white_level, 8.0);
  EXPECT_NEAR(level_at(-s - 0.5 * board.border_mm, 0.0), options.white_level, 8.0);  // Border.
  EXPECT_NEAR(level_at(-s - 2.0 * board.border_mm, 0.0), options.background_level, 8.0);
  ASSERT_EQ(corners.size(), 54u);
}

TEST(Chessboard, BadInputsGiveErrorsNamingTheField) {
  const CameraModel camera = Webcam();
  std::vector<uint8_t> pixels(1280u * 960u);
  Chessboard board;
  board.inner_cols = 1;
  EXPECT_THAT(
      RenderChessboard(camera, Rigid3d(), board, {}, 1, pixels.data(), 1280, nullptr).message(),
      HasSubstr("inner_cols"));
  ChessboardRenderOptions options;
  options.supersampling = 0;
  EXPECT_THAT(
      RenderChessboard(camera, Rigid3d(), Chessboard{}, options, 1, pixels.data(), 1280, nullptr)
          .message(),
      HasSubstr("supersampling"));
  EXPECT_THAT(
      RenderChessboard(camera, Rigid3d(), Chessboard{}, {}, 1, nullptr, 1280, nullptr).message(),
      HasSubstr("pixels"));
  EXPECT_THAT(RenderChessboard(camera, Rigid3d(), Chessboard{}, {}, 1, pixels.data(), 100, nullptr)
                  .message(),
              HasSubstr("stride"));
  ChessboardPoseOptions pose_options;
  pose_options.min_fill = 0.9;
  pose_options.max_fill = 0.5;
  EXPECT_THAT(pose_options.Check().message(), HasSubstr("min_fill"));
  EXPECT_TRUE(MakeChessboardPoses(camera, Chessboard{}, 3, 1, pose_options).empty());
}

}  // namespace
}  // namespace mocap::sim
