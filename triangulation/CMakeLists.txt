# SPDX-License-Identifier: Apache-2.0
# triangulation: calibration (intrinsics, wand, floor), bundle adjustment, correspondence and
# triangulation.
mocap_add_library(mocap_triangulation
  SRCS
    floor_calibration.cc
    intrinsics_calibration.cc
    reconstructor.cc
    skeleton_fit.cc
    triangulate.cc
    wand_calibration.cc
    wand_detect.cc
  DEPS
    mocap_core
  PRIVATE_DEPS
    Ceres::ceres
    opencv_calib3d
    opencv_imgcodecs
    opencv_imgproc
    opencv_core
)
