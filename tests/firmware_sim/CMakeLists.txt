# SPDX-License-Identifier: Apache-2.0
mocap_add_test(firmware_sim_body_test SRCS body_test.cc DEPS mocap_firmware_sim)
mocap_add_test(firmware_sim_renderer_test SRCS renderer_test.cc DEPS mocap_firmware_sim)
mocap_add_test(firmware_sim_sim_world_test SRCS sim_world_test.cc DEPS mocap_firmware_sim)
mocap_add_test(firmware_sim_sim_backend_test SRCS sim_backend_test.cc DEPS mocap_firmware_sim)
