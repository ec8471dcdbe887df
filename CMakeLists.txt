# SPDX-License-Identifier: Apache-2.0
# Top-level build of the mocap capture tool: one library per folder, apps, tests.
cmake_minimum_required(VERSION 3.25)
project(mocap VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MOCAP_WERROR "Treat warnings in project code as errors" OFF)
option(MOCAP_BUILD_TESTS "Build the GoogleTest suites" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(MocapDependencies)
include(MocapHelpers)

# Data files shipped with the tool (marker sets); the build tree gets a copy so
# build/bin/mocap finds them next to itself.
set(MOCAP_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

add_subdirectory(core)
add_subdirectory(acquisition)
add_subdirectory(triangulation)
add_subdirectory(firmware_sim)
add_subdirectory(apps)
add_subdirectory(bench)

if(MOCAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
