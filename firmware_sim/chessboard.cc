// SPDX-License-Identifier: Apache-2.0
// Chessboard rendering (supersampled ray casting onto the board plane through the lens model,
// separable Gaussian blur, seeded noise) and seeded board poses filling a camera's view.
#include "firmware_sim/chessboard.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <utility>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr uint64_t kBoardNoiseStream = 0x43484553ull;  // "CHES"
constexpr uint64_t kBoardPoseStream = 0x504f5345ull;   // "POSE"
constexpr int kUndistortStepPx = 2;                    // Spacing of the ray table.
constexpr int kOutlineSamplesPerEdge = 64;

// Points along the outline of the board (border included), board frame.
std::vector<Eigen::Vector3d> BoardOutline(const Chessboard& board) {
  const double x0 = -board.square_mm - board.border_mm;
  const double y0 = -board.square_mm - board.border_mm;
  const double x1 = board.inner_cols * board.square_mm + board.border_mm;
  const double y1 = board.inner_rows * board.square_mm + board.border_mm;
  const Eigen::Vector3d corners[4] = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  std::vector<Eigen::Vector3d> outline;
  for (int e = 0; e < 4; ++e) {
    for (int i = 0; i < kOutlineSamplesPerEdge; ++i) {
      const double s = static_cast<double>(i) / kOutlineSamplesPerEdge;
      outline.push_back((1.0 - s) * corners[e] + s * corners[(e + 1) % 4]);
    }
  }
  return outline;
}

// Pixel bounding box [x0, x1] x [y0, y1] of the board's image (clipped to the image), or
// nullopt when part of the outline cannot be projected (then the whole image is cast).
struct PixelBox {
  int x0, y0, x1, y1;
};
std::optional<PixelBox> BoardPixelBox(const CameraModel& camera, const Rigid3d& cam_from_board,
                                      const Chessboard& board) {
  const int width = camera.intrinsics().width;
  const int height = camera.intrinsics().height;
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x;
  double hi_x = -lo_x, hi_y = -lo_x;
  for (const Eigen::Vector3d& point : BoardOutline(board)) {
    const auto pixel = camera.ProjectFromCam(cam_from_board * point);
    if (!pixel) return std::nullopt;
    lo_x = std::min(lo_x, pixel->x());
    lo_y = std::min(lo_y, pixel->y());
    hi_x = std::max(hi_x, pixel->x());
    hi_y = std::max(hi_y, pixel->y());
  }
  // A few pixels of slack: the outline between samples bulges under distortion.
  PixelBox box;
  box.x0 = std::clamp(static_cast<int>(std::floor(lo_x)) - 3, 0, width - 1);
  box.y0 = std::clamp(static_cast<int>(std::floor(lo_y)) - 3, 0, height - 1);
  box.x1 = std::clamp(static_cast<int>(std::ceil(hi_x)) + 3, 0, width - 1);
  box.y1 = std::clamp(static_cast<int>(std::ceil(hi_y)) + 3, 0, height - 1);
  if (hi_x < 0 || hi_y < 0 || lo_x > width - 1 || lo_y > height - 1) box = {0, 0, -1, -1};
  return box;
}

// Separable Gaussian blur of a float image in place (edges clamped).
void GaussianBlur(double sigma, int width, int height, std::vector<float>* image) {
  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<float> kernel(static_cast<size_t>(2 * radius + 1));
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    const double w = std::exp(-0.5 * i * i / (sigma * sigma));
    kernel[static_cast<size_t>(i + radius)] = static_cast<float>(w);
    sum += w;
  }
  for (float& w : kernel) w = static_cast<float>(w / sum);
  std::vector<float> line(static_cast<size_t>(std::max(width, height)));
  float* data = image->data();
  const auto at = [width](int x, int y) { return static_cast<size_t>(y) * width + x; };
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      float acc = 0.0f;
      for (int i = -radius; i <= radius; ++i) {
        acc +=
            kernel[static_cast<size_t>(i + radius)] * data[at(std::clamp(x + i, 0, width - 1), y)];
      }
      line[static_cast<size_t>(x)] = acc;
    }
    std::copy(line.begin(), line.begin() + width, data + at(0, y));
  }
  for (int x = 0; x < width; ++x) {
    for (int y = 0; y < height; ++y) {
      float acc = 0.0f;
      for (int i = -radius; i <= radius; ++i) {
        acc +=
            kernel[static_cast<size_t>(i + radius)] * data[at(x, std::clamp(y + i, 0, height - 1))];
      }
      line[static_cast<size_t>(y)] = acc;
    }
    for (int y = 0; y < height; ++y) data[at(x, y)] = line[static_cast<size_t>(y)];
  }
}

}  // namespace

Status Chessboard::Check() const {
  if (inner_cols < 2 || inner_cols > 100)
    return Status::Error("chessboard: inner_cols must be in 2..100");
  if (inner_rows < 2 || inner_rows > 100)
    return Status::Error("chessboard: inner_rows must be in 2..100");
  if (!(square_mm > 0.0 && square_mm < 1000.0)) {
    return Status::Error("chessboard: square_mm must be in (0, 1000)");
  }
  if (!(border_mm >= 0.0 && border_mm < 1000.0)) {
    return Status::Error("chessboard: border_mm must be in [0, 1000)");
  }
  return Status::Ok();
}

Eigen::Vector3d Chessboard::CornerInBoard(int c, int r) const {
  return Eigen::Vector3d(c * square_mm, r * square_mm, 0.0);
}

Status ChessboardRenderOptions::Check() const {
  if (supersampling < 1 || supersampling > 16) {
    return Status::Error("chessboard render: supersampling must be in 1..16");
  }
  if (!(blur_sigma_px >= 0.0 && blur_sigma_px <= 10.0)) {
    return Status::Error("chessboard render: blur_sigma_px must be in [0, 10]");
  }
  if (!(noise_sigma >= 0.0 && noise_sigma <= 50.0)) {
    return Status::Error("chessboard render: noise_sigma must be in [0, 50]");
  }
  for (const auto& [name, level] : {std::pair<const char*, double>{"black_level", black_level},
                                    {"white_level", white_level},
                                    {"background_level", background_level}}) {
    if (!(level >= 0.0 && level <= 255.0)) {
      return Status::Error(std::string("chessboard render: ") + name + " must be in [0, 255]");
    }
  }
  if (!(white_level > black_level)) {
    return Status::Error("chessboard render: white_level must exceed black_level");
  }
  return Status::Ok();
}

Status ChessboardPoseOptions::Check() const {
  if (!(max_tilt_deg >= 0.0 && max_tilt_deg <= 75.0)) {
    return Status::Error("chessboard poses: max_tilt_deg must be in [0, 75]");
  }
  if (!(max_spin_deg >= 0.0 && max_spin_deg <= 180.0)) {
    return Status::Error("chessboard poses: max_spin_deg must be in [0, 180]");
  }
  if (!(min_fill > 0.0 && min_fill <= max_fill && max_fill <= 1.0)) {
    return Status::Error("chessboard poses: need 0 < min_fill <= max_fill <= 1");
  }
  if (!(margin_px >= 0.0 && margin_px < 1000.0)) {
    return Status::Error("chessboard poses: margin_px must be in [0, 1000)");
  }
  return Status::Ok();
}

Status RenderChessboard(const CameraModel& camera, const Rigid3d& world_from_board,
                        const Chessboard& board, const ChessboardRenderOptions& options,
                        uint64_t seed, uint8_t* pixels, int stride_bytes,
                        std::vector<Eigen::Vector2d>* true_corners_px) {
  if (Status s = board.Check(); !s.ok()) return s;
  if (Status s = options.Check(); !s.ok()) return s;
  const int width = camera.intrinsics().width;
  const int height = camera.intrinsics().height;
  if (width <= 0 || height <= 0)
    return Status::Error("chessboard render: camera has no image size");
  if (pixels == nullptr) return Status::Error("chessboard render: pixels is null");
  if (stride_bytes < width) return Status::Error("chessboard render: stride_bytes below the width");

  const Rigid3d cam_from_board = camera.cam_from_world() * world_from_board;
  if (true_corners_px != nullptr) {
    true_corners_px->resize(static_cast<size_t>(board.num_corners()));
    for (int r = 0; r < board.inner_rows; ++r) {
      for (int c = 0; c < board.inner_cols; ++c) {
        const auto pixel = camera.ProjectFromCam(cam_from_board * board.CornerInBoard(c, r));
        (*true_corners_px)[static_cast<size_t>(r * board.inner_cols + c)] =
            pixel ? *pixel : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
      }
    }
  }

  std::vector<float> image(static_cast<size_t>(width) * height,
                           static_cast<float>(options.background_level));
  const PixelBox box =
      BoardPixelBox(camera, cam_from_board, board).value_or(PixelBox{0, 0, width - 1, height - 1});
  if (box.x1 >= box.x0 && box.y1 >= box.y0) {
    // Ray table: normalized (undistorted) coordinates at pixel positions box.x0 - 0.5 +
    // i * step, box.y0 - 0.5 + j * step; NaN where the lens model has no ray.
    const int grid_w = (box.x1 - box.x0 + 1) / kUndistortStepPx + 2;
    const int grid_h = (box.y1 - box.y0 + 1) / kUndistortStepPx + 2;
    std::vector<Eigen::Vector2d> rays(static_cast<size_t>(grid_w) * grid_h);
    for (int j = 0; j < grid_h; ++j) {
      for (int i = 0; i < grid_w; ++i) {
        const Eigen::Vector2d pixel(box.x0 - 0.5 + i * kUndistortStepPx,
                                    box.y0 - 0.5 + j * kUndistortStepPx);
        const auto normalized = camera.NormalizedFromPixel(pixel);
        rays[static_cast<size_t>(j) * grid_w + i] =
            normalized ? *normalized
                       : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
      }
    }
    const Rigid3d board_from_cam = cam_from_board.Inverse();
    const Eigen::Matrix3d rotation = board_from_cam.RotationMatrix();
    const Eigen::Vector3d origin = board_from_cam.translation;  // Camera centre, board frame.
    const double sq = board.square_mm;
    const double x_lo = -sq - board.border_mm, x_hi = board.inner_cols * sq + board.border_mm;
    const double y_lo = -sq - board.border_mm, y_hi = board.inner_rows * sq + board.border_mm;
    const int n = options.supersampling;
    const double inv_samples = 1.0 / (n * n);
    const auto shade = [&](const Eigen::Vector2d& normalized) {
      const Eigen::Vector3d direction =
          rotation * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0);
      if (!std::isfinite(direction.z()) || std::abs(direction.z()) < 1e-12) {
        return options.background_level;
      }
      const double lambda = -origin.z() / direction.z();
      if (!(lambda > 0.0)) return options.background_level;  // The plane is behind the camera.
      const double bx = origin.x() + lambda * direction.x();
      const double by = origin.y() + lambda * direction.y();
      if (bx < x_lo || bx > x_hi || by < y_lo || by > y_hi) return options.background_level;
      if (bx < -sq || bx >= board.inner_cols * sq || by < -sq || by >= board.inner_rows * sq) {
        return options.white_level;  // The border.
      }
      const int64_t i = static_cast<int64_t>(std::floor(bx / sq)) + 1;
      const int64_t j = static_cast<int64_t>(std::floor(by / sq)) + 1;
      return (i + j) % 2 == 0 ? options.black_level : options.white_level;
    };
    for (int y = box.y0; y <= box.y1; ++y) {
      for (int x = box.x0; x <= box.x1; ++x) {
        double sum = 0.0;
        for (int sy = 0; sy < n; ++sy) {
          // Position in the ray table, in steps from its origin (pixel box.x0 - 0.5).
          const double gy = (y - box.y0 + (sy + 0.5) / n) / kUndistortStepPx;
          const int j = std::min(static_cast<int>(gy), grid_h - 2);
          const double fy = gy - j;
          for (int sx = 0; sx < n; ++sx) {
            const double gx = (x - box.x0 + (sx + 0.5) / n) / kUndistortStepPx;
            const int i = std::min(static_cast<int>(gx), grid_w - 2);
            const double fx = gx - i;
            const size_t k = static_cast<size_t>(j) * grid_w + i;
            const Eigen::Vector2d normalized =
                (1.0 - fy) * ((1.0 - fx) * rays[k] + fx * rays[k + 1]) +
                fy * ((1.0 - fx) * rays[k + grid_w] + fx * rays[k + grid_w + 1]);
            sum += shade(normalized);
          }
        }
        image[static_cast<size_t>(y) * width + x] = static_cast<float>(sum * inv_samples);
      }
    }
  }

  if (options.blur_sigma_px > 0.0) GaussianBlur(options.blur_sigma_px, width, height, &image);
  SplitMix64 rng(HashKeys({seed, kBoardNoiseStream}));
  for (int y = 0; y < height; ++y) {
    uint8_t* row = pixels + static_cast<std::ptrdiff_t>(y) * stride_bytes;
    for (int x = 0; x < width; ++x) {
      double value = image[static_cast<size_t>(y) * width + x];
      if (options.noise_sigma > 0.0) value += options.noise_sigma * rng.Normal();
      row[x] = static_cast<uint8_t>(std::clamp(std::lround(value), 0l, 255l));
    }
  }
  return Status::Ok();
}

std::vector<Rigid3d> MakeChessboardPoses(const CameraModel& camera, const Chessboard& board,
                                         int count, uint64_t seed,
                                         const ChessboardPoseOptions& options) {
  std::vector<Rigid3d> poses;
  if (!board.Check().ok() || !options.Check().ok() || count <= 0) return poses;
  const Intrinsics& k = camera.intrinsics();
  if (k.width <= 0 || k.height <= 0 || k.fx <= 0.0) return poses;
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double extent_mm = std::max(board.inner_cols + 1, board.inner_rows + 1) * board.square_mm +
                           2.0 * board.border_mm;
  const Eigen::Vector3d center_in_board(0.5 * (board.inner_cols - 1) * board.square_mm,
                                        0.5 * (board.inner_rows - 1) * board.square_mm, 0.0);
  const std::vector<Eigen::Vector3d> outline = BoardOutline(board);
  // Aim points in turn: centre, then the four corners, then the four edge middles (fractions
  // of the image), so the first few poses already spread over the view.
  static constexpr double kAims[9][2] = {{0.5, 0.5},  {0.2, 0.2},  {0.8, 0.8},
                                         {0.8, 0.2},  {0.2, 0.8},  {0.5, 0.18},
                                         {0.5, 0.82}, {0.18, 0.5}, {0.82, 0.5}};
  const Rigid3d world_from_cam = camera.cam_from_world().Inverse();
  for (int p = 0; p < count; ++p) {
    SplitMix64 rng(HashKeys({seed, kBoardPoseStream, static_cast<uint64_t>(p)}));
    const double* aim = kAims[p % 9];
    double u = aim[0] + rng.Uniform(-0.06, 0.06);
    double v = aim[1] + rng.Uniform(-0.06, 0.06);
    double fill = rng.Uniform(options.min_fill, options.max_fill);
    const double tilt = options.max_tilt_deg * kDeg * rng.Uniform();
    const double tilt_axis = rng.Uniform(0.0, 2.0 * std::numbers::pi);
    const double spin = options.max_spin_deg * kDeg * rng.Uniform(-1.0, 1.0);
    const Eigen::Quaterniond rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(
            tilt, Eigen::Vector3d(std::cos(tilt_axis), std::sin(tilt_axis), 0.0))) *
        Eigen::Quaterniond(Eigen::AngleAxisd(spin, Eigen::Vector3d::UnitZ()));
    // Shrink and move towards the centre until the whole board is inside the image.
    Rigid3d cam_from_board;
    for (int attempt = 0; attempt < 60; ++attempt) {
      const Eigen::Vector2d aim_px(u * (k.width - 1), v * (k.height - 1));
      const auto normalized = camera.NormalizedFromPixel(aim_px);
      const double depth = k.fx * extent_mm / (fill * k.width);
      const Eigen::Vector2d ray = normalized ? *normalized : Eigen::Vector2d::Zero();
      cam_from_board = Rigid3d(
          rotation, depth * Eigen::Vector3d(ray.x(), ray.y(), 1.0) - (rotation * center_in_board));
      bool inside = true;
      for (const Eigen::Vector3d& point : outline) {
        const auto pixel = camera.ProjectFromCam(cam_from_board * point);
        if (!pixel || !camera.InImage(*pixel, options.margin_px)) {
          inside = false;
          break;
        }
      }
      if (inside) break;
      fill *= 0.95;
      u = 0.5 + 0.95 * (u - 0.5);
      v = 0.5 + 0.95 * (v - 0.5);
    }
    poses.push_back(world_from_cam * cam_from_board);
  }
  return poses;
}

}  // namespace mocap::sim
