# SPDX-License-Identifier: Apache-2.0
# mocap_add_library / mocap_add_executable / mocap_add_test: every target gets the
# same warnings, include rules and output folders.

set(MOCAP_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
    -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wnull-dereference
    -Wimplicit-fallthrough)
if(MOCAP_WERROR)
  list(APPEND MOCAP_WARNING_FLAGS -Werror)
endif()

function(mocap_target_defaults target)
  target_compile_options(${target} PRIVATE ${MOCAP_WARNING_FLAGS})
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

# mocap_add_library(NAME SRCS a.cc b.cc DEPS lib1 lib2 PRIVATE_DEPS lib3)
# Public headers are included as "<folder>/<header>.h" from the project root.
function(mocap_add_library name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SRCS})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  mocap_target_defaults(${name})
endfunction()

function(mocap_add_executable name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  mocap_target_defaults(${name})
endfunction()

# mocap_add_test(NAME SRCS a_test.cc DEPS lib): one GoogleTest binary, its tests
# registered with CTest one by one (gtest_discover_tests).
include(GoogleTest)
function(mocap_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  # Shared test helpers: #include "common/...".
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    MOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MOCAP_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  mocap_target_defaults(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()
