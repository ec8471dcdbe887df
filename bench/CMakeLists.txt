# SPDX-License-Identifier: Apache-2.0
# bench: Google Benchmark programs (each with its baseline in the same run) and fuzz targets.

# libFuzzer targets (scripts/fuzz_c3d.sh builds and runs them). They need clang; the normal
# build leaves them out and does not need clang.
option(MOCAP_BUILD_FUZZERS "Build the libFuzzer targets (requires clang)" OFF)
if(MOCAP_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "mocap: MOCAP_BUILD_FUZZERS needs clang (configure with CXX=clang++), "
                        "the compiler is ${CMAKE_CXX_COMPILER_ID}")
  endif()
  set(MOCAP_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
      -fno-omit-frame-pointer -g)
  # The reader is compiled into the target itself (not linked from mocap_core) so that all of
  # it carries the fuzzer's coverage instrumentation and the sanitizers.
  mocap_add_executable(fuzz_c3d_reader
    SRCS fuzz_c3d_reader.cc ${PROJECT_SOURCE_DIR}/core/c3d_reader.cc
    DEPS Eigen3::Eigen)
  target_include_directories(fuzz_c3d_reader PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(fuzz_c3d_reader PRIVATE ${MOCAP_FUZZ_FLAGS})
  target_link_options(fuzz_c3d_reader PRIVATE ${MOCAP_FUZZ_FLAGS})
endif()

# Detection speed against its baselines, all in one run (Google Benchmark).
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(FATAL_ERROR "mocap: Google Benchmark not found. Install the Debian package "
                      "'libbenchmark-dev' or run scripts/setup.sh.")
endif()
mocap_add_executable(bench_detect SRCS bench_detect.cc
  DEPS mocap_acquisition mocap_firmware_sim benchmark::benchmark opencv_core opencv_imgproc
       opencv_features2d)
# Centroid accuracy against the Cramér–Rao bound and the OpenCV baseline.
mocap_add_executable(detect_accuracy SRCS detect_accuracy.cc
  DEPS mocap_acquisition opencv_core opencv_imgproc)
# Wand calibration: our global solver against the pairwise (chained stereo) baseline.
mocap_add_executable(calib_study SRCS calib_study.cc
  DEPS mocap_apps mocap_triangulation mocap_firmware_sim mocap_core)
# Skeleton solving speed: the seed's solver and the least-squares fit next to the template
# evaluation and a marker pass.
mocap_add_executable(bench_solve SRCS bench_solve.cc
  DEPS mocap_core mocap_triangulation mocap_firmware_sim benchmark::benchmark)
# Gap filling: every method against the simulator's truth and on real walking data (walk1).
mocap_add_executable(gap_fill_study SRCS gap_fill_study.cc
  DEPS mocap_core mocap_triangulation mocap_firmware_sim)
# Skeleton solvers against the simulator's truth: both solvers on both templates, per motion.
mocap_add_executable(skeleton_study SRCS skeleton_study.cc DEPS mocap_apps mocap_core)
# GigE Vision ingest: K simulated GigE cameras through the aravis backend with detection, next to
# Aravis's own receiver (arv-camera-test-0.8) streaming the same cameras.
mocap_add_executable(bench_gige SRCS bench_gige.cc
  DEPS mocap_acquisition mocap_firmware_sim benchmark::benchmark)
