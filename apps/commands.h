// SPDX-License-Identifier: Apache-2.0
// The `mocap` sub-commands: each returns the process exit code and prints its own errors.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/marker_take.h"
#include "core/status.h"

namespace mocap::apps {

struct DemoOptions {
  std::string out_dir;  // Empty: ./takes/demo-<time>.
  int cameras = 8;
  double fps = 120.0;
  double seconds = 4.0;
  std::string motion = "grand_battement";
  uint64_t seed = 1;
  // The simulated studio: its honest defaults (docs/simulator.md), or with `ideal` every
  // imperfection off (for comparison); `sim_options` ("KEY=VALUE", firmware_sim/sim_options.h)
  // then set single effects, and drop_probability (< 0: the simulator's default) last.
  bool ideal = false;
  std::vector<std::string> sim_options;
  double drop_probability = -1.0;
  bool learn_masks = true;    // Learn static-reflection masks from the empty volume first.
  bool split_merged = false;  // Split blobs of two touching markers (see DetectorOptions).
  // Model-fit refinement of centroids: "none", "flagged" or "all" (see CentroidRefinement).
  std::string refine = "none";
  // Studio workflow: wave the wand (wand_seconds), solve the rig from nominal lenses (focal
  // length 5 % off), lay the L-frame, then capture with the solved calibration. Off: the
  // simulator's true calibration (for comparison).
  bool calibrate = true;
  double wand_seconds = 60.0;
  std::string wand = "wand500";
  int wand_max_frames = 2500;
  // Serve the simulated rig as GigE Vision cameras on loopback (in a network namespace of the
  // process's own) and capture every take through the `aravis` backend, in real time.
  bool over_gige = false;
  bool quiet = false;
};
int RunDemo(const DemoOptions& options);

// `mocap devices`: every camera the hardware backends see (aravis: GigE Vision discovery on
// every interface, USB3 Vision on the bus), what each offers and whether this host may open it.
struct DevicesOptions {
  bool json = false;
};
int RunDevices(const DevicesOptions& options);

// `mocap calibrate wand`: every camera's lens and pose from a wand wave, recorded live (the
// simulated rig unless rig.toml names other cameras) or read from a recorded take.
struct CalibrateWandOptions {
  std::string rig_path;    // rig.toml; empty: the simulated rig (nominal focal 5 % off).
  std::string take_dir;    // Re-run on a recorded wand take instead of capturing.
  std::string record_dir;  // Where a live wave is recorded (default ./takes/wand-<time>).
  std::string out_path = "calibration.toml";
  std::string wand = "wand500";
  // The simulated rig and wave.
  int cameras = 8;
  double fps = 120.0;
  double seconds = 60.0;
  uint64_t seed = 1;
  int max_frames = 2500;
  // The simulated studio of a live wave (as mocap demo's): --ideal, --sim KEY=VALUE.
  bool ideal = false;
  std::vector<std::string> sim_options;
  bool quiet = false;
};
int RunCalibrateWand(const CalibrateWandOptions& options);

// `mocap calibrate floor`: moves a calibration into the floor frame set by an L-frame (live on
// the simulated rig, or from a recorded floor take).
struct CalibrateFloorOptions {
  std::string calibration_path = "calibration.toml";
  std::string rig_path;
  std::string take_dir;
  std::string record_dir;  // Default ./takes/floor-<time>.
  std::string out_path;    // Default: calibration_path (updated in place, atomically).
  std::string target = "lframe4";
  int cameras = 8;
  double fps = 120.0;
  double seconds = 1.0;
  uint64_t seed = 1;
  bool ideal = false;  // The simulated studio of a live floor take (--ideal, --sim).
  std::vector<std::string> sim_options;
  bool quiet = false;
};
int RunCalibrateFloor(const CalibrateFloorOptions& options);

// `mocap calibrate intrinsics`: one camera's lens from chessboard images (visible light).
struct CalibrateIntrinsicsOptions {
  std::string images_dir;
  std::string board;  // "WxH" inner corners, e.g. "9x6".
  double square_mm = 25.0;
  std::string out_path;  // Optional calibration.toml with this one camera.
  std::string name = "cam_0";
  bool tangential = false;
  bool k3 = false;
};
int RunCalibrateIntrinsics(const CalibrateIntrinsicsOptions& options);

struct ReconstructOptions {
  std::string images_dir;
  std::string calibration_path;
  double fps = 120.0;
  std::string out_path;
  int threshold = 40;
  bool quiet = false;
};
int RunReconstruct(const ReconstructOptions& options);

// `mocap c3d info FILE`: the header, parameter groups, labels, frame range, rate, units, analog
// channels, events, reader warnings and per-marker gap statistics of a C3D (or TRC) file.
struct C3dInfoOptions {
  std::string path;
};
int RunC3dInfo(const C3dInfoOptions& options);

// `mocap c3d convert IN OUT`: IN is .c3d or .trc, OUT's extension picks the format: .trc, .csv
// or .c3d (re-written by us: labels, descriptions, rate, first frame, residuals and camera
// masks kept). Labels a format cannot hold (empty, too long, duplicated, control characters)
// are renamed, with a note on stderr.
struct C3dConvertOptions {
  std::string in_path;
  std::string out_path;
  std::string trc_units = "mm";  // Units of a .trc output: "mm" or "m".
  bool y_up = false;             // .trc output rotated into OpenSim's Y-up frame.
  bool quiet = false;            // No summary line.

  Status Check() const;
};
int RunC3dConvert(const C3dConvertOptions& options);

// `mocap sim export`: the simulator's ground truth as files with known truth for the later
// stages: the labeled marker take (optional noise and occlusion or random gaps), the static
// trial (the "static" clip, same rig, seed and marker set, noise but no gaps), the true joint
// centres (TRC) and the true segment poses and joint rotations (CSV). Errors name the option.
struct SimExportOptions {
  std::string motion = "grand_battement";
  std::string out_path;                 // --out: .c3d (or .trc).
  std::string static_path;              // --static: .c3d (or .trc); empty: none.
  double static_seconds = 2.0;          // --static-seconds.
  double seconds = 4.0;                 // --seconds.
  double fps = 120.0;                   // --fps.
  int cameras = 8;                      // --cameras: the rig whose views decide occlusion gaps.
  std::string marker_set = "ballet72";  // --marker-set: ballet72, superandre30 or a .toml.
  double noise_mm = 0.0;                // --noise-mm: Gaussian sigma per coordinate.
  std::string gaps = "none";            // --gaps: none, occlusion, random.
  int gap_count = 10;                   // --gap-count (random gaps).
  std::string gap_seconds = "0.1,1.0";  // --gap-seconds MIN,MAX (random gaps).
  uint64_t seed = 1;                    // --seed: the rig, performer, noise and gaps.
  std::string truth_trc_path;           // --truth-trc: true joint centres; empty: none.
  std::string truth_angles_path;        // --truth-angles: true segment poses (CSV); empty: none.
  // The simulated studio (as mocap demo's): --ideal, --sim KEY=VALUE.
  bool ideal = false;
  std::vector<std::string> sim_options;
  bool quiet = false;

  // Messages name the option ("--noise-mm must be ...").
  Status Check() const;
};
int RunSimExport(const SimExportOptions& options);

// `mocap sim cameras`: the simulated rig served as GigE Vision cameras (firmware_sim's
// GigeCameraServer) on 127.0.0.2 .. N+1 inside a loopback-only network namespace the command
// enters first, until Ctrl-C (SIGINT, SIGTERM) or --seconds.
struct SimCamerasOptions {
  int count = 8;   // --count: the first N cameras of the simulated rig.
  double fps = 0;  // --fps: 0 for the simulated world's default.
  std::string motion = "grand_battement";
  bool ideal = false;  // --ideal, --sim KEY=VALUE: the simulated studio (as mocap demo's).
  std::vector<std::string> sim_options;
  double seconds = 0;  // --seconds: 0 serves until a signal.

  Status Check() const;
};
int RunSimCameras(const SimCamerasOptions& options);

// A marker file as the commands read it: .c3d (residual resolution kept for re-writing, reader
// warnings) or .trc by extension.
struct MarkerInput {
  MarkerTake take;
  float residual_scale_mm = 0.01f;
  std::vector<std::string> warnings;
};
StatusOr<MarkerInput> ReadMarkerInput(const std::string& path);

// The extension of `path` in lower case with its dot (".c3d"), or "" when it has none.
std::string LowerExtension(const std::string& path);

// `mocap fill IN --static STATIC --out OUT`: fills the gaps of every marker (core/gap_fill.h)
// and prints the table of gaps, methods and the reasons of those left unfilled.
struct FillOptions {
  std::string in_path;
  std::string static_path;      // The static trial (same labels); without it the rigid method uses
                                // the frames next to each gap.
  std::string out_path;         // .c3d or .trc.
  std::string method = "auto";  // auto, rigid, spline, pattern, skeleton.
  int max_gap_frames = 0;       // 0: no limit.
  // Skeleton template for the skeleton fill (kSkeleton, and kAuto after the rigid method): the
  // take is solved by the least-squares fit (triangulation/skeleton_fit.h) on the static
  // trial's calibration and the solved skeleton predicts the missing markers. The fit, not the
  // seed's solver, because it still solves a segment with one of its markers missing, which is
  // exactly the frame a fill needs. Empty: no skeleton fill.
  std::string skeleton;
  bool quiet = false;  // No table.

  Status Check() const;
};
int RunFill(const FillOptions& options);

// `mocap solve IN --static STATIC --skeleton NAME --out OUT.bvh`: calibrates the subject on the
// static trial, solves every frame (the seed's FK/IK solver or the global least-squares fit) and
// writes the BVH, the joint angles and hip residuals (CSV) and optionally the markers with the
// joint centres (TRC); `--compare OTHER` solves the take with a second skeleton as well and
// reports the two side by side.
struct SolveOptions {
  std::string in_path;
  std::string static_path;
  std::string skeleton = "ballet72";  // Built-in name or a .toml template.
  std::string out_path;               // .bvh
  std::string trc_path;               // Markers and joint centres; empty: none.
  std::string csv_path;               // Joint angles; empty: OUT with _angles.csv for .bvh.
  std::string euler = "ZXY";          // "seed" or a BVH channel order.
  std::string solver = "seed";        // "seed" or "optimize".
  // Gaps filled before solving (the seed's first step: restore lost markers from their rigid
  // neighbours): a GapFillMethod name, or "none". Residuals are still measured against the
  // measured markers only.
  std::string fill = "auto";
  int fill_max_gap_frames = 0;  // Longest gap filled (0: no limit).
  std::string compare;          // A second skeleton; empty: none.
  std::string report_path;      // JSON summary (and comparison); empty: none.
  std::string subject_path;     // Write the subject calibration (subject.toml); empty: no.
  std::string units = "cm";     // BVH length unit: mm, cm, m.
  bool z_up = false;            // BVH in our Z-up frame (default: Y up for animation tools).
  bool animate_hips = false;    // BVH: position channels on hips and shoulders.
  bool quiet = false;

  Status Check() const;
};
int RunSolve(const SolveOptions& options);

// Per-marker sample statistics of `mocap c3d info`. A gap is a maximal run of invalid frames
// with a valid sample on both sides; invalid frames before the first or after the last valid
// sample are the marker being absent, not gaps (nothing to fill there).
struct MarkerGapStats {
  std::string label;
  int64_t valid_samples = 0;
  int64_t gaps = 0;
  int64_t longest_gap_frames = 0;  // 0 when there are no gaps.
  int64_t first_valid_frame = -1;  // File frame numbers; -1 when no sample is valid.
  int64_t last_valid_frame = -1;
};
std::vector<MarkerGapStats> ComputeGapStats(const MarkerTake& take);

// The text `mocap c3d info` prints for `path` (.c3d, or .trc by extension), or the error.
StatusOr<std::string> C3dInfoText(const std::string& path);

}  // namespace mocap::apps
