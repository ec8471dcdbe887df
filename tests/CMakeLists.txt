# SPDX-License-Identifier: Apache-2.0
# GoogleTest suites, one folder per library.
add_subdirectory(core)
add_subdirectory(acquisition)
add_subdirectory(triangulation)
add_subdirectory(firmware_sim)
add_subdirectory(apps)
