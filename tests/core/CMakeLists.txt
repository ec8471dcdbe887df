# SPDX-License-Identifier: Apache-2.0
mocap_add_test(core_camera_test SRCS camera_test.cc DEPS mocap_core)
mocap_add_test(core_calibration_io_test SRCS calibration_io_test.cc DEPS mocap_core)
mocap_add_test(core_c3d_writer_test SRCS c3d_writer_test.cc DEPS mocap_core)
mocap_add_test(core_marker_set_test SRCS marker_set_test.cc DEPS mocap_core)
mocap_add_test(core_tracker_test SRCS tracker_test.cc DEPS mocap_core)
mocap_add_test(core_trc_test SRCS trc_test.cc DEPS mocap_core)
mocap_add_test(core_c3d_roundtrip_test SRCS c3d_roundtrip_test.cc DEPS mocap_core)
mocap_add_test(core_c3d_reader_test SRCS c3d_reader_test.cc DEPS mocap_core)
