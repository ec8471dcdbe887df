// SPDX-License-Identifier: Apache-2.0
// A planar chessboard target for the intrinsics of visible-light cameras: rendered through the
// full camera model (anti-aliased, blurred, noisy) with the true pixel of every inner corner,
// and seeded board poses that fill a camera's view.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/rigid3d.h"
#include "core/status.h"

namespace mocap::sim {

// The board. Board frame: origin at the first inner corner, X along a row of inner corners,
// Y down the columns, Z = X x Y (away from a camera that sees the printed side the right way
// up, as OpenCV's board frame). Inner corner (c, r) is at (c, r, 0) * square_mm; the squares
// span [-1, inner_cols] x [-1, inner_rows] squares, the square touching the origin's
// upper-left (-X, -Y) is black; a white border of border_mm surrounds them.
struct Chessboard {
  int inner_cols = 9;  // Inner corners per row (squares per row minus one).
  int inner_rows = 6;  // Inner corners per column.
  double square_mm = 25.0;
  double border_mm = 25.0;  // White margin around the squares (the corner finder needs it).

  Status Check() const;
  int num_corners() const { return inner_cols * inner_rows; }
  // Inner corner (c, r) in the board frame (mm); index = r * inner_cols + c.
  Eigen::Vector3d CornerInBoard(int c, int r) const;
};

struct ChessboardRenderOptions {
  int supersampling = 6;         // Samples per pixel along each axis (box-filter anti-aliasing).
  double blur_sigma_px = 0.8;    // Gaussian blur of the optics (px); 0 = none.
  double noise_sigma = 1.5;      // Gaussian read noise (grey levels); 0 = none.
  double black_level = 30.0;     // Grey levels of the black squares,
  double white_level = 215.0;    // of the white squares and border,
  double background_level = 90;  // and of everything beyond the board.

  Status Check() const;
};

// Renders camera `camera`'s Mono8 image (intrinsics().width x height, `stride_bytes` per row)
// of `board` at world_from_board: each pixel the mean of supersampling^2 rays through the lens
// model (distortion included) hitting the board plane, then blurred and with noise drawn from
// `seed`. `true_corners_px` (if not null) receives the projection of every inner corner through
// the camera model, index r * inner_cols + c (NaN for a corner behind the camera). The rays
// come from an undistortion table every 2 px, bilinearly interpolated (under 0.001 px of error
// for the rig's lenses). Deterministic; allocates its working images (not a per-frame path).
// Errors: invalid options, null pixels, a stride below the width.
Status RenderChessboard(const CameraModel& camera, const Rigid3d& world_from_board,
                        const Chessboard& board, const ChessboardRenderOptions& options,
                        uint64_t seed, uint8_t* pixels, int stride_bytes,
                        std::vector<Eigen::Vector2d>* true_corners_px);

struct ChessboardPoseOptions {
  double max_tilt_deg = 45.0;  // Tilt of the board away from facing the camera.
  double max_spin_deg = 30.0;  // Rotation of the board in its own plane.
  // Board size in the image (its longer side over the image width), drawn in this range.
  double min_fill = 0.3;
  double max_fill = 0.7;
  double margin_px = 8.0;  // The whole board, border included, stays this far inside.

  Status Check() const;
};

// `count` board poses (world_from_board) for `camera`, deterministic from `seed`, that together
// fill its view: the board centre aimed in turn at the image's centre, edges and corners (with
// jitter), near and far (fill), tilted up to max_tilt_deg about a random in-plane axis and spun
// up to max_spin_deg, each wholly inside the image. Invalid options give an empty list.
std::vector<Rigid3d> MakeChessboardPoses(const CameraModel& camera, const Chessboard& board,
                                         int count, uint64_t seed,
                                         const ChessboardPoseOptions& options = {});

}  // namespace mocap::sim
