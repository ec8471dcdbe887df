# SPDX-License-Identifier: Apache-2.0
# triangulation: correspondence across cameras and triangulation (calibration arrives later).
mocap_add_library(mocap_triangulation
  SRCS
    reconstructor.cc
    triangulate.cc
  DEPS
    mocap_core
)
