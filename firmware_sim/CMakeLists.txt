# SPDX-License-Identifier: Apache-2.0
# firmware_sim: simulated performer, rig, renderer and clocks; registers the `sim` backend;
# serves the simulated cameras as GigE Vision devices (GVCP: Aravis's fake camera; GVSP: ours).
mocap_add_library(mocap_firmware_sim
  SRCS
    body.cc
    calibration_scene.cc
    chessboard.cc
    gige_camera.cc
    gvsp_sender.cc
    motion.cc
    pixel_pack.cc
    renderer.cc
    rig.cc
    sensor.cc
    sim_backend.cc
    sim_options.cc
    sim_world.cc
    soft_tissue.cc
    truth_export.cc
  DEPS
    mocap_core
    mocap_acquisition
  PRIVATE_DEPS
    PkgConfig::Aravis
)
