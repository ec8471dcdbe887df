# SPDX-License-Identifier: Apache-2.0
mocap_add_test(triangulation_triangulate_test SRCS triangulate_test.cc DEPS mocap_triangulation)
mocap_add_test(triangulation_reconstructor_test SRCS reconstructor_test.cc DEPS mocap_triangulation)
