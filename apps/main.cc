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
      "The studio workflow on a simulated rig: learn static-reflection masks from the empty "
      "volume, wave the wand and solve every camera from nominal lenses, lay the L-frame, then "
      "capture a simulated performer, reconstruct the markers in 3D and compare everything "
      "with ground truth. Writes rig.toml, masks/, wand/ and floor/ takes, calibration.toml, "
      "raw.sqlite, markers.c3d and report.json.");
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
                   "Probability that a camera drops a frame (default: the simulated studio's, "
                   "5e-4)")
      ->check(CLI::Range(0.0, 0.5));
  demo_cmd->add_flag("--ideal", demo.ideal,
                     "Turn every imperfection of the simulated studio off (sensor noise, "
                     "vignetting, partial occlusion, worn markers, motion blur, strobes and "
                     "floor reflections in view, glints, soft tissue, exposure offsets, clock "
                     "drift, drops): the simulator the old figures came from, for comparison");
  demo_cmd
      ->add_option("--sim", demo.sim_options,
                   "KEY=VALUE: set one effect of the simulated studio (e.g. shot_noise=0, "
                   "sync=free_run, exposure_us=1000; every key: docs/simulator.md); repeatable")
      ->type_name("KEY=VALUE");
  bool no_masks = false;
  demo_cmd->add_flag("--no-masks", no_masks,
                     "Skip learning static-reflection masks from the empty volume");
  demo_cmd->add_flag("--split-merged", demo.split_merged,
                     "Split blobs of two touching markers into two centroids (more markers on "
                     "small rigs, slightly larger 3D error; off by default)");
  demo_cmd
      ->add_option("--refine", demo.refine,
                   "Model-fit refinement of centroids: none; flagged (partly occluded blobs the "
                   "splitter left whole, and large split pairs); all (also every round marker: "
                   "slow)")
      ->check(CLI::IsMember({"none", "flagged", "all"}))
      ->capture_default_str();
  bool true_calibration = false;
  demo_cmd->add_flag("--true-calibration", true_calibration,
                     "Skip the wand wave and floor: capture with the simulator's true "
                     "calibration (for comparison)");
  demo_cmd->add_option("--wand-seconds", demo.wand_seconds, "Length of the wand wave (s)")
      ->check(CLI::Range(2.0, 3600.0))
      ->capture_default_str();
  demo_cmd->add_option("--wand", demo.wand, "Wand: wand500, twand5 or a .toml file")
      ->capture_default_str();
  demo_cmd->add_flag("--over-gige", demo.over_gige,
                     "Serve the simulated rig as GigE Vision cameras on loopback (inside a network "
                     "namespace of its own; needs root) and capture every take through the aravis "
                     "backend in real time, the cameras hardware-triggered by a simulated sync "
                     "unit. Cameras are 1280x1024; use e.g. --cameras 4 --fps 60 on two cores");
  demo_cmd->add_flag("-q,--quiet", demo.quiet, "No progress output");

  mocap::apps::CalibrateWandOptions wand;
  mocap::apps::CalibrateFloorOptions floor;
  mocap::apps::CalibrateIntrinsicsOptions intrinsics;
  CLI::App* calibrate_cmd = app.add_subcommand(
      "calibrate",
      "Calibrate the rig as a studio does: wave the wand (lenses and poses), lay the L-frame on "
      "the floor (world frame), or calibrate one lens from chessboard images.");
  calibrate_cmd->require_subcommand(1);
  CLI::App* wand_cmd = calibrate_cmd->add_subcommand(
      "wand",
      "Solve every camera's lens and pose from a wand wave: recorded live on the rig (the "
      "simulated one unless --rig names others) into a take folder, or re-run on a recorded "
      "take. Prints a table per camera (wand views, reprojection RMS, image coverage, rating, "
      "advice) and writes calibration.toml.");
  wand_cmd->add_option("--rig", wand.rig_path,
                       "rig.toml (default: the simulated rig, nominal focal length 5 % off)");
  wand_cmd->add_option("--take", wand.take_dir, "Re-run on a recorded wand take folder")
      ->check(CLI::ExistingDirectory);
  wand_cmd->add_option("--record", wand.record_dir,
                       "Folder the live wave is recorded to (default ./takes/wand-<time>)");
  wand_cmd->add_option("--out", wand.out_path, "calibration.toml to write")->capture_default_str();
  wand_cmd->add_option("--wand", wand.wand, "Wand: wand500, twand5 or a .toml file")
      ->capture_default_str();
  wand_cmd->add_option("--cameras", wand.cameras, "Simulated rig: number of cameras")
      ->check(CLI::Range(2, 64))
      ->capture_default_str();
  wand_cmd->add_option("--fps", wand.fps, "Simulated rig: frame rate (Hz)")
      ->check(CLI::Range(1.0, 2000.0))
      ->capture_default_str();
  wand_cmd->add_option("--seconds", wand.seconds, "Simulated wave: length (s)")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  wand_cmd->add_option("--seed", wand.seed, "Simulated rig and wave: seed")->capture_default_str();
  wand_cmd
      ->add_option("--max-frames", wand.max_frames,
                   "Wand frames chosen for the solve (well spread over every image)")
      ->check(CLI::Range(50, 1000000))
      ->capture_default_str();
  wand_cmd->add_flag("--ideal", wand.ideal,
                     "Simulated wave: the studio without its imperfections (for comparison)");
  wand_cmd
      ->add_option("--sim", wand.sim_options,
                   "Simulated wave: KEY=VALUE, one effect of the simulated studio "
                   "(docs/simulator.md); repeatable")
      ->type_name("KEY=VALUE");
  wand_cmd->add_flag("-q,--quiet", wand.quiet, "No progress output");

  CLI::App* floor_cmd = calibrate_cmd->add_subcommand(
      "floor",
      "Move a calibration into the floor frame of an L-frame laid on the floor (origin at its "
      "corner, X along the long arm, Z up): live on the simulated rig or from a floor take.");
  floor_cmd->add_option("--calibration", floor.calibration_path, "calibration.toml to move")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  floor_cmd->add_option("--rig", floor.rig_path, "rig.toml (default: the simulated rig)");
  floor_cmd->add_option("--take", floor.take_dir, "Use a recorded floor take folder")
      ->check(CLI::ExistingDirectory);
  floor_cmd->add_option("--record", floor.record_dir,
                        "Folder the live floor take is recorded to (default ./takes/floor-<time>)");
  floor_cmd->add_option("--out", floor.out_path, "Output calibration.toml (default: update it)");
  floor_cmd->add_option("--target", floor.target, "Floor frame: lframe4 or a .toml file")
      ->capture_default_str();
  floor_cmd->add_option("--cameras", floor.cameras, "Simulated rig: number of cameras")
      ->check(CLI::Range(2, 64))
      ->capture_default_str();
  floor_cmd->add_option("--fps", floor.fps, "Simulated rig: frame rate (Hz)")
      ->check(CLI::Range(1.0, 2000.0))
      ->capture_default_str();
  floor_cmd->add_option("--seconds", floor.seconds, "Simulated floor take: length (s)")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  floor_cmd->add_option("--seed", floor.seed, "Simulated rig: seed (as for the wand wave)")
      ->capture_default_str();
  floor_cmd->add_flag("--ideal", floor.ideal,
                      "Simulated floor take: the studio without its imperfections (the floor "
                      "frame at the origin; use with a wave taken --ideal)");
  floor_cmd
      ->add_option("--sim", floor.sim_options,
                   "Simulated floor take: KEY=VALUE, one effect of the simulated studio; "
                   "repeatable")
      ->type_name("KEY=VALUE");
  floor_cmd->add_flag("-q,--quiet", floor.quiet, "No progress output");

  CLI::App* intrinsics_cmd = calibrate_cmd->add_subcommand(
      "intrinsics",
      "Calibrate one camera's lens from chessboard images (visible-light cameras): focal "
      "length, principal point, distortion.");
  intrinsics_cmd->add_option("--images", intrinsics.images_dir, "Folder of chessboard images")
      ->required()
      ->check(CLI::ExistingDirectory);
  intrinsics_cmd->add_option("--board", intrinsics.board, "Inner corners WxH, e.g. 9x6")
      ->required();
  intrinsics_cmd->add_option("--square", intrinsics.square_mm, "Square size (mm)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  intrinsics_cmd->add_option("--out", intrinsics.out_path,
                             "Write a calibration.toml with this camera (pose not calibrated)");
  intrinsics_cmd->add_option("--name", intrinsics.name, "Camera name in --out")
      ->capture_default_str();
  intrinsics_cmd->add_flag("--tangential", intrinsics.tangential, "Also solve p1, p2");
  intrinsics_cmd->add_flag("--k3", intrinsics.k3, "Also solve k3");

  mocap::apps::FillOptions fill;
  CLI::App* fill_cmd = app.add_subcommand(
      "fill",
      "Fill the gaps of a labeled marker take: the seed's method (three neighbours that move "
      "rigidly with the missing marker, their frame, the marker's place in it from the static "
      "trial), spline for short gaps, pattern (follow a correlated marker), skeleton (the take "
      "solved by the least-squares fit predicts the marker; --skeleton); auto picks per gap. "
      "Prints every gap, the method used and why a gap stayed unfilled.");
  fill_cmd->add_option("IN", fill.in_path, "Labeled take (.c3d or .trc)")
      ->required()
      ->check(CLI::ExistingFile);
  fill_cmd->add_option("--static", fill.static_path, "Static trial with the same labels")
      ->check(CLI::ExistingFile);
  fill_cmd->add_option("--out", fill.out_path, "Output .c3d or .trc")->required();
  fill_cmd->add_option("--method", fill.method, "auto, rigid, spline, pattern or skeleton")
      ->check(CLI::IsMember({"auto", "rigid", "spline", "pattern", "skeleton"}))
      ->capture_default_str();
  fill_cmd
      ->add_option("--max-gap", fill.max_gap_frames,
                   "Longest gap (frames) any method fills; 0: no limit")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  fill_cmd
      ->add_option("--skeleton", fill.skeleton,
                   "Skeleton template (ballet72, superandre30 or a .toml) for the skeleton fill: "
                   "the take is solved by the least-squares fit and the skeleton predicts each "
                   "missing marker (needs --static)")
      ->capture_default_str();
  fill_cmd->add_flag("-q,--quiet", fill.quiet, "No gap table");

  mocap::apps::SolveOptions solve;
  CLI::App* solve_cmd = app.add_subcommand(
      "solve",
      "Solve a hierarchical skeleton from a labeled take: calibrate the subject on the static "
      "trial (bone lengths, hip capsules, markers in their segments), then per frame the seed's "
      "FK spine and IK limbs aimed at the hip and shoulder capsules, or a global least-squares "
      "fit of the joint rotations to all markers. Writes the BVH, the joint angles with the hip "
      "residuals (CSV) and optionally the markers with the joint centres (TRC).");
  solve_cmd->add_option("IN", solve.in_path, "Labeled take (.c3d or .trc)")
      ->required()
      ->check(CLI::ExistingFile);
  solve_cmd->add_option("--static", solve.static_path, "Static trial with the same labels")
      ->required()
      ->check(CLI::ExistingFile);
  solve_cmd->add_option("--skeleton", solve.skeleton, "Template: ballet72, superandre30 or a .toml")
      ->capture_default_str();
  solve_cmd->add_option("--out", solve.out_path, "Output .bvh")->required();
  solve_cmd->add_option("--trc", solve.trc_path, "Also write markers and joint centres (.trc)");
  solve_cmd->add_option("--csv", solve.csv_path,
                        "Joint angles, hip and marker residuals (default: OUT_angles.csv)");
  solve_cmd
      ->add_option("--euler", solve.euler,
                   "Angles: seed (the seed's equation 4-1) or a BVH order XYZ, XZY, YXZ, YZX, "
                   "ZXY, ZYX")
      ->capture_default_str();
  solve_cmd
      ->add_option("--solver", solve.solver,
                   "seed (FK + IK to the capsules) or optimize (least squares on all markers)")
      ->check(CLI::IsMember({"seed", "optimize"}))
      ->capture_default_str();
  solve_cmd
      ->add_option("--fill", solve.fill,
                   "Fill gaps before solving (the seed's first step): auto, rigid, spline, "
                   "pattern or none")
      ->check(CLI::IsMember({"none", "auto", "rigid", "spline", "pattern"}))
      ->capture_default_str();
  solve_cmd
      ->add_option("--fill-max-gap", solve.fill_max_gap_frames,
                   "Longest gap (frames) filled before solving; 0: no limit")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  solve_cmd->add_option("--compare", solve.compare,
                        "Also solve with this skeleton (e.g. superandre30) and report both side "
                        "by side: joint angles, marker residuals, hip behaviour");
  solve_cmd->add_option("--report", solve.report_path, "JSON summary (and the comparison)");
  solve_cmd->add_option("--subject", solve.subject_path,
                        "Write the subject calibration (subject.toml)");
  solve_cmd->add_option("--units", solve.units, "BVH length unit: mm, cm or m")
      ->check(CLI::IsMember({"mm", "cm", "m"}))
      ->capture_default_str();
  solve_cmd->add_flag("--z-up", solve.z_up,
                      "BVH in the capture's Z-up frame (default: Y up, as animation tools expect)");
  solve_cmd->add_flag("--animate-hips", solve.animate_hips,
                      "BVH: position channels on the hips and shoulders too, so the seed's hip "
                      "shift is in the file (zero OFFSET there; default: only the root moves)");
  solve_cmd->add_flag("-q,--quiet", solve.quiet, "No progress output");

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

  mocap::apps::SimExportOptions sim_export;
  CLI::App* sim_cmd =
      app.add_subcommand("sim",
                         "The simulated studio: its ground truth as data files, its cameras on the "
                         "wire.");
  sim_cmd->require_subcommand(1);
  CLI::App* sim_export_cmd = sim_cmd->add_subcommand(
      "export",
      "Write the simulator's ground truth as a labeled C3D take (every marker of the marker set "
      "in every frame, optionally with Gaussian noise and occlusion or random gaps), optionally "
      "the static trial (the 'static' clip: same rig, seed and marker set, noise but no gaps), "
      "the true joint centres (TRC) and the true segment poses and joint rotations (CSV), so "
      "that gap filling and skeleton solving can be scored against known truth. Residuals are "
      "the noise sigma; camera masks are the cameras that see each marker.");
  sim_export_cmd
      ->add_option("--motion", sim_export.motion,
                   "Motion clip: static, walk, grand_battement, arabesque, pirouette")
      ->capture_default_str();
  sim_export_cmd->add_option("--out", sim_export.out_path, "Output take: FILE.c3d (or .trc)")
      ->required();
  sim_export_cmd->add_option("--static", sim_export.static_path,
                             "Also write the static trial: STATIC.c3d (or .trc)");
  sim_export_cmd
      ->add_option("--static-seconds", sim_export.static_seconds, "Length of the static trial (s)")
      ->capture_default_str();
  sim_export_cmd->add_flag("--ideal", sim_export.ideal,
                           "The simulated studio without its imperfections (markers on bone, no "
                           "soft tissue, exact exposures): for comparison");
  sim_export_cmd
      ->add_option("--sim", sim_export.sim_options,
                   "KEY=VALUE: set one effect of the simulated studio (docs/simulator.md); "
                   "repeatable")
      ->type_name("KEY=VALUE");
  sim_export_cmd->add_option("--seconds", sim_export.seconds, "Length of the take (s)")
      ->capture_default_str();
  sim_export_cmd->add_option("--fps", sim_export.fps, "Frame rate (Hz)")->capture_default_str();
  sim_export_cmd
      ->add_option("--cameras", sim_export.cameras,
                   "Cameras of the simulated rig (decide the occlusion gaps and camera masks)")
      ->capture_default_str();
  sim_export_cmd
      ->add_option("--marker-set", sim_export.marker_set,
                   "Marker set: ballet72, superandre30 or a marker-set .toml file")
      ->capture_default_str();
  sim_export_cmd
      ->add_option("--noise-mm", sim_export.noise_mm,
                   "Gaussian noise added to each coordinate (sigma, mm)")
      ->capture_default_str();
  sim_export_cmd
      ->add_option("--gaps", sim_export.gaps,
                   "Missing samples: none; occlusion (where fewer than 2 cameras see the "
                   "marker); random (--gap-count gaps of --gap-seconds, seeded)")
      ->capture_default_str();
  sim_export_cmd
      ->add_option("--gap-count", sim_export.gap_count,
                   "Random gaps: number of gaps in the take (each on one marker)")
      ->capture_default_str();
  sim_export_cmd
      ->add_option("--gap-seconds", sim_export.gap_seconds,
                   "Random gaps: length range MIN,MAX in seconds (whole frames)")
      ->capture_default_str();
  sim_export_cmd->add_option("--seed", sim_export.seed, "Seed of the rig, performer, noise, gaps")
      ->capture_default_str();
  sim_export_cmd->add_option("--truth-trc", sim_export.truth_trc_path,
                             "Also write the true joint centres of every segment as TRC");
  sim_export_cmd->add_option("--truth-angles", sim_export.truth_angles_path,
                             "Also write the true segment poses and joint rotations as CSV");
  sim_export_cmd->add_flag("-q,--quiet", sim_export.quiet, "No summary lines");

  mocap::apps::DevicesOptions devices;
  CLI::App* devices_cmd = app.add_subcommand(
      "devices",
      "List every camera the hardware backends see (aravis: GigE Vision discovery on every "
      "interface, USB3 Vision on the bus) with vendor, model, serial, firmware, link (interface, "
      "address, MTU, packet size), sensor, pixel formats, whether trigger, PTP and a strobe "
      "output are offered, and whether this host may open it. Discovery broadcasts: on a "
      "machine that must not, run it in a loopback-only namespace (unshare -n).");
  devices_cmd->add_flag("--json", devices.json, "Print the list as JSON");
  mocap::apps::SimCamerasOptions sim_cameras;
  CLI::App* sim_cameras_cmd = sim_cmd->add_subcommand(
      "cameras",
      "Serve the simulated rig as GigE Vision cameras (GVCP/GVSP through Aravis's fake camera, "
      "our GenICam description, the rendered frames) on 127.0.0.2, 127.0.0.3, ... inside a "
      "loopback-only network namespace this command enters first (needs root), until Ctrl-C or "
      "--seconds. Prints each camera's address, serial, user id, MAC and size, and the nsenter "
      "line that runs Aravis's tools (arv-camera-test-0.8, arv-viewer-0.8) against them from "
      "another shell. See docs/cameras.md.");
  sim_cameras_cmd
      ->add_option("--count", sim_cameras.count, "Serve the first N cameras of the simulated rig")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  sim_cameras_cmd->add_option("--fps", sim_cameras.fps,
                              "Frame rate the cameras start with (Hz; default: the simulated "
                              "world's); a client may set AcquisitionFrameRate");
  sim_cameras_cmd
      ->add_option("--motion", sim_cameras.motion,
                   "Motion clip: static, walk, grand_battement, arabesque, pirouette")
      ->capture_default_str();
  sim_cameras_cmd->add_flag("--ideal", sim_cameras.ideal,
                            "The simulated studio without its imperfections (for comparison)");
  sim_cameras_cmd
      ->add_option("--sim", sim_cameras.sim_options,
                   "KEY=VALUE: set one effect of the simulated studio; repeatable")
      ->type_name("KEY=VALUE");
  sim_cameras_cmd->add_option("--seconds", sim_cameras.seconds,
                              "Stop after this long (s); default: serve until Ctrl-C");

  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr, so stdout carries only the summaries.
  spdlog::set_default_logger(spdlog::stderr_color_mt("mocap"));
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
  demo.learn_masks = !no_masks;
  demo.calibrate = !true_calibration;
  if (demo_cmd->parsed()) return mocap::apps::RunDemo(demo);
  if (devices_cmd->parsed()) return mocap::apps::RunDevices(devices);
  if (rec_cmd->parsed()) return mocap::apps::RunReconstruct(reconstruct);
  if (fill_cmd->parsed()) return mocap::apps::RunFill(fill);
  if (solve_cmd->parsed()) return mocap::apps::RunSolve(solve);
  if (wand_cmd->parsed()) return mocap::apps::RunCalibrateWand(wand);
  if (floor_cmd->parsed()) return mocap::apps::RunCalibrateFloor(floor);
  if (intrinsics_cmd->parsed()) return mocap::apps::RunCalibrateIntrinsics(intrinsics);
  if (c3d_info_cmd->parsed()) return mocap::apps::RunC3dInfo(c3d_info);
  if (c3d_convert_cmd->parsed()) return mocap::apps::RunC3dConvert(c3d_convert);
  if (sim_export_cmd->parsed()) return mocap::apps::RunSimExport(sim_export);
  if (sim_cameras_cmd->parsed()) return mocap::apps::RunSimCameras(sim_cameras);
  return 1;
}
