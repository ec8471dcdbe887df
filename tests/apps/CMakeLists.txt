# SPDX-License-Identifier: Apache-2.0
mocap_add_test(apps_demo_test SRCS demo_test.cc DEPS mocap_apps TIMEOUT 600)
