# SPDX-License-Identifier: Apache-2.0
mocap_add_test(apps_demo_test SRCS demo_test.cc DEPS mocap_apps TIMEOUT 600)
mocap_add_test(apps_reconstruct_test SRCS reconstruct_test.cc DEPS mocap_apps opencv_imgcodecs opencv_imgproc opencv_calib3d opencv_core)
mocap_add_test(apps_c3d_command_test SRCS c3d_command_test.cc DEPS mocap_apps)
mocap_add_test(apps_calibrate_test SRCS calibrate_test.cc DEPS mocap_apps opencv_imgcodecs opencv_core TIMEOUT 600)
mocap_add_test(apps_sim_command_test SRCS sim_command_test.cc DEPS mocap_apps)
mocap_add_test(apps_fill_command_test SRCS fill_command_test.cc DEPS mocap_apps)
mocap_add_test(apps_solve_command_test SRCS solve_command_test.cc DEPS mocap_apps)
mocap_add_test(apps_bvh_import_test SRCS bvh_import_test.cc DEPS mocap_apps)
