// SPDX-License-Identifier: Apache-2.0
// The `mocap` command line: sub-commands wiring the libraries together.
#include <cstdio>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "apps/commands.h"

int main(int argc, char** argv) {
  CLI::App app{
      "mocap: optical motion capture. Cameras -> sub-pixel marker centroids -> synchronized "
      "frame sets -> triangulated 3D markers -> C3D and TRC."};
  app.set_version_flag("--version", "mocap " MOCAP_VERSION);
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Debug logging");

  mocap::apps::DemoOptions demo;
  CLI::App* demo_cmd = app.add_subcommand(
      "demo",
      "Capture a simulated performer with a simulated rig, reconstruct the markers in 3D and "
      "compare them with ground truth. Writes markers.c3d, calibration.toml and report.json.");
  demo_cmd->add_option("--out", demo.out_dir, "Output folder (default ./takes/demo-<time>)");
  demo_cmd->add_option("--cameras", demo.cameras, "Number of cameras on the ring")
      ->check(CLI::Range(2, 64))
      ->capture_default_str();
  demo_cmd->add_option("--fps", demo.fps, "Frame rate (Hz)")
      ->check(CLI::Range(1.0, 2000.0))
      ->capture_default_str();
  demo_cmd->add_option("--seconds", demo.seconds, "Length of the take (s)")
      ->check(CLI::Range(0.01, 3600.0))
      ->capture_default_str();
  demo_cmd
      ->add_option("--motion", demo.motion,
                   "Motion clip: static, walk, grand_battement, arabesque, pirouette")
      ->capture_default_str();
  demo_cmd->add_option("--seed", demo.seed, "Seed of the rig, performer and noise")
      ->capture_default_str();
  demo_cmd
      ->add_option("--drop-probability", demo.drop_probability,
                   "Probability that a camera drops a frame")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  bool no_masks = false;
  demo_cmd->add_flag("--no-masks", no_masks,
                     "Skip learning static-reflection masks from the empty volume");
  demo_cmd->add_flag("--split-merged", demo.split_merged,
                     "Split blobs of two touching markers into two centroids (more markers on "
                     "small rigs, slightly larger 3D error; off by default)");
  demo_cmd->add_flag("-q,--quiet", demo.quiet, "No progress output");

  mocap::apps::ReconstructOptions reconstruct;
  CLI::App* rec_cmd = app.add_subcommand(
      "reconstruct",
      "Reconstruct 3D markers from image sequences: one folder per camera (named as in "
      "calibration.toml) of 8-bit grey PNG or PGM frames in name order.");
  rec_cmd->add_option("--images", reconstruct.images_dir, "Folder holding one folder per camera")
      ->required()
      ->check(CLI::ExistingDirectory);
  rec_cmd->add_option("--calibration", reconstruct.calibration_path, "calibration.toml")
      ->required()
      ->check(CLI::ExistingFile);
  rec_cmd->add_option("--fps", reconstruct.fps, "Frame rate of the sequences (Hz)")
      ->check(CLI::Range(0.001, 100000.0))
      ->capture_default_str();
  rec_cmd->add_option("--out", reconstruct.out_path, "Output C3D file")->required();
  rec_cmd
      ->add_option("--threshold", reconstruct.threshold,
                   "Grey level above which a pixel belongs to a marker")
      ->check(CLI::Range(1, 254))
      ->capture_default_str();
  rec_cmd->add_flag("-q,--quiet", reconstruct.quiet, "No progress output");

  mocap::apps::C3dInfoOptions c3d_info;
  mocap::apps::C3dConvertOptions c3d_convert;
  CLI::App* c3d_cmd =
      app.add_subcommand("c3d", "Inspect C3D (and TRC) marker files and convert between formats.");
  c3d_cmd->require_subcommand(1);
  CLI::App* c3d_info_cmd = c3d_cmd->add_subcommand(
      "info",
      "Print a C3D file's header, parameter groups, labels, frame range, rate, units, analog "
      "channels, events, reader warnings and per-marker valid samples and gaps.");
  c3d_info_cmd->add_option("FILE", c3d_info.path, "C3D (or .trc) file")->required();
  CLI::App* c3d_convert_cmd = c3d_cmd->add_subcommand(
      "convert",
      "Convert IN (.c3d or .trc) to OUT; OUT's extension picks the format: .trc (OpenSim), "
      ".csv, or .c3d (re-written by mocap).");
  c3d_convert_cmd->add_option("IN", c3d_convert.in_path, "Input .c3d or .trc file")->required();
  c3d_convert_cmd->add_option("OUT", c3d_convert.out_path, "Output .trc, .csv or .c3d file")
      ->required();
  c3d_convert_cmd
      ->add_option("--trc-units", c3d_convert.trc_units, "Units of a .trc output: mm or m")
      ->check(CLI::IsMember({"mm", "m"}))
      ->capture_default_str();
  c3d_convert_cmd->add_flag("--y-up", c3d_convert.y_up,
                            "Rotate a .trc output into OpenSim's Y-up frame: (x, y, z) -> "
                            "(x, z, -y)");
  c3d_convert_cmd->add_flag("-q,--quiet", c3d_convert.quiet, "No summary line");

  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr, so stdout carries only the summaries.
  spdlog::set_default_logger(spdlog::stderr_color_mt("mocap"));
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
  demo.learn_masks = !no_masks;
  if (demo_cmd->parsed()) return mocap::apps::RunDemo(demo);
  if (rec_cmd->parsed()) return mocap::apps::RunReconstruct(reconstruct);
  if (c3d_info_cmd->parsed()) return mocap::apps::RunC3dInfo(c3d_info);
  if (c3d_convert_cmd->parsed()) return mocap::apps::RunC3dConvert(c3d_convert);
  return 1;
}
