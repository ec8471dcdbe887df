# SPDX-License-Identifier: Apache-2.0
# apps: the `mocap` command line, wiring the libraries together.
mocap_add_library(mocap_apps
  SRCS
    c3d_command.cc
    calibrate_command.cc
    demo.cc
    gige_studio.cc
    devices_command.cc
    fill_command.cc
    evaluation.cc
    pipeline.cc
    reconstruct.cc
    sim_cameras_command.cc
    sim_command.cc
    skeleton_compare.cc
    solve_command.cc
    studio.cc
    take_writer.cc
  DEPS
    mocap_core
    mocap_acquisition
    mocap_triangulation
    mocap_firmware_sim
    nlohmann_json::nlohmann_json
)
# The project version, for --version and the MANUFACTURER:VERSION_LABEL of the files we write.
target_compile_definitions(mocap_apps PUBLIC MOCAP_VERSION="${PROJECT_VERSION}")
mocap_add_executable(mocap SRCS main.cc DEPS mocap_apps CLI11::CLI11 spdlog::spdlog)
