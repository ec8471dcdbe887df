// SPDX-License-Identifier: Apache-2.0
// Wand calibration study: on a synthetic 60 s, 120 Hz wand wave through the simulated 8-camera
// rig, our global solver against the pairwise (chained stereo, no global adjustment) baseline,
// both started from nominal lenses (focal 5 % off, no distortion) and unknown poses.
//
// Usage: calib_study [noise_px=0.05] [seconds=60] [rate_hz=120] [strays=0] [seed=1]
//                    [cameras=8] [tangential=1] [k3=1]
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/calibration_target.h"
#include "firmware_sim/rig.h"
#include "tests/triangulation/synthetic_wand_wave.h"
#include "triangulation/wand_calibration.h"

namespace {

using mocap::triangulation::WandCalibrationResult;
namespace synth = mocap::triangulation::testing;

double Arg(int argc, char** argv, const std::string& key, double fallback) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind(key + "=", 0) == 0) return std::atof(a.c_str() + key.size() + 1);
  }
  return fallback;
}

struct Row {
  const char* label;
  double ours;
  double baseline;
  const char* format;
};

}  // namespace

int main(int argc, char** argv) {
  const double noise_px = Arg(argc, argv, "noise_px", 0.05);
  const double seconds = Arg(argc, argv, "seconds", 60);
  const double rate_hz = Arg(argc, argv, "rate_hz", 120);
  const double strays = Arg(argc, argv, "strays", 0.0);
  const auto seed = static_cast<uint64_t>(Arg(argc, argv, "seed", 1));

  mocap::sim::RigOptions rig_options;
  rig_options.num_cameras = static_cast<int>(Arg(argc, argv, "cameras", 8));
  rig_options.seed = seed;
  if (auto s = rig_options.Check(); !s.ok()) {
    std::fprintf(stderr, "calib_study: %s\n", s.message().c_str());
    return 1;
  }
  const std::vector<mocap::CameraModel> truth = mocap::sim::MakeRig(rig_options);
  auto wand = mocap::LoadBuiltinCalibrationTarget("wand500");
  if (!wand.ok()) {
    std::fprintf(stderr, "calib_study: %s\n", wand.message().c_str());
    return 1;
  }
  synth::WandWaveOptions wave_options;
  wave_options.frames = static_cast<int>(seconds * rate_hz);
  wave_options.rate_hz = rate_hz;
  wave_options.noise_px = noise_px;
  wave_options.stray_view_fraction = strays;
  wave_options.seed = seed + 100;
  const synth::WandWave wave = synth::MakeWandWave(truth, *wand, wave_options);

  std::vector<std::string> names;
  for (const auto& c : truth) names.push_back(c.name());
  const std::vector<mocap::Intrinsics> nominal = synth::NominalLenses(truth, 1.05);
  mocap::triangulation::WandCalibrationOptions options;
  options.refine_tangential = Arg(argc, argv, "tangential", 1) != 0;
  options.refine_k3 = Arg(argc, argv, "k3", 1) != 0;

  std::printf(
      "wand wave: %.0f s at %.0f Hz, %zu frames with the wand, %d views (%d stray), "
      "centroid noise RMS %.4f px (sigma %.3f px per axis), nominal focal +5 %%\n",
      seconds, rate_hz, wave.samples.size(), wave.views, wave.stray_views, wave.centroid_rms_px,
      noise_px);
  std::printf("options: max_frames %d, refine_tangential %d, refine_k3 %d, threads %d\n\n",
              options.max_frames, options.refine_tangential ? 1 : 0, options.refine_k3 ? 1 : 0,
              options.num_threads);

  auto ours = mocap::triangulation::CalibrateFromWand(
      wave.samples, *wand, names, nominal, options,
      [](const std::string& line) { std::printf("  %s\n", line.c_str()); });
  if (!ours.ok()) {
    std::fprintf(stderr, "calib_study: ours: %s\n", ours.message().c_str());
    return 1;
  }
  auto baseline =
      mocap::triangulation::CalibrateFromWandPairwise(wave.samples, *wand, names, nominal, options);
  if (!baseline.ok()) {
    std::fprintf(stderr, "calib_study: baseline: %s\n", baseline.message().c_str());
    return 1;
  }
  std::printf("\nours:\n%s\n", ours->report.Table().c_str());
  std::printf("solver: %s\n\n", ours->report.solver_summary.c_str());
  std::printf("pairwise baseline:\n%s\n", baseline->report.Table().c_str());

  const synth::RigErrors e_ours = synth::CompareWithTruth(ours->cameras, truth);
  const synth::RigErrors e_base = synth::CompareWithTruth(baseline->cameras, truth);
  const WandCalibrationResult& o = *ours;
  const WandCalibrationResult& b = *baseline;
  const Row rows[] = {
      {"reprojection RMS (px)", o.report.reprojection_rms_px, b.report.reprojection_rms_px,
       "%12.4f"},
      {"  / centroid noise RMS", o.report.reprojection_rms_px / wave.centroid_rms_px,
       b.report.reprojection_rms_px / wave.centroid_rms_px, "%12.3f"},
      {"wand length error mean (mm)", o.report.wand_length_error_mm_mean,
       b.report.wand_length_error_mm_mean, "%12.4f"},
      {"wand length error std (mm)", o.report.wand_length_error_mm_std,
       b.report.wand_length_error_mm_std, "%12.4f"},
      {"camera position error max (mm)", e_ours.position_max_mm, e_base.position_max_mm, "%12.3f"},
      {"camera rotation error max (deg)", e_ours.rotation_max_deg, e_base.rotation_max_deg,
       "%12.5f"},
      {"focal error max (%)", 100.0 * e_ours.focal_max_fraction, 100.0 * e_base.focal_max_fraction,
       "%12.4f"},
      {"principal point error max (px)", e_ours.principal_point_max_px,
       e_base.principal_point_max_px, "%12.3f"},
      {"solve seconds", o.report.solve_seconds, b.report.solve_seconds, "%12.2f"},
  };
  std::printf("%-34s %12s %12s\n", "figure", "ours", "pairwise");
  for (const Row& r : rows) {
    std::printf("%-34s ", r.label);
    std::printf(r.format, r.ours);
    std::printf(" ");
    std::printf(r.format, r.baseline);
    std::printf("\n");
  }
  return 0;
}
