# SPDX-License-Identifier: Apache-2.0
# GoogleTest suites, one folder per library.
add_subdirectory(core)
add_subdirectory(acquisition)
add_subdirectory(triangulation)
add_subdirectory(firmware_sim)
add_subdirectory(apps)

# core uses no other folder; triangulation and acquisition never include each other.
add_test(NAME Layering.FoldersIncludeOnlyWhatTheyMayUse
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layering.sh ${PROJECT_SOURCE_DIR})
