# SPDX-License-Identifier: Apache-2.0
# acquisition: camera backends and registry, frame-set assembly, marker detection.
mocap_add_library(mocap_acquisition
  SRCS
    camera_backend.cc
    files_backend.cc
    frame_set_assembler.cc
    marker_detector.cc
    blob_split.cc
    blob_fit.cc
    detector_scan.cc
    capture_session.cc
    static_mask.cc
    pooled_camera.cc
    raw_store.cc
    pixel_formats.cc
    loopback_namespace.cc
    aravis_backend.cc
  DEPS
    mocap_core
    Threads::Threads
  PRIVATE_DEPS
    PkgConfig::SQLite3
    PkgConfig::Aravis
    opencv_imgcodecs
    opencv_imgproc
    opencv_core
)
