// SPDX-License-Identifier: Apache-2.0
// The table of the simulated studio's options: name, description and field.
#include "firmware_sim/sim_options.h"

#include <charconv>
#include <cstdint>
#include <functional>
#include <variant>

namespace mocap::sim {
namespace {

using Field = std::variant<double*, int*, bool*, std::string*, uint64_t*>;

struct Entry {
  SimOptionKey key;
  std::function<Field(SimWorldOptions&)> field;  // Empty for "ideal".
};

const std::vector<Entry>& Entries() {
  using O = SimWorldOptions;
  static const std::vector<Entry> entries = {
      {{"ideal", "1: start from the simulator without a studio's imperfections (for comparison)"},
       {}},
      {{"cameras", "number of cameras on the ring"}, [](O& o) -> Field { return &o.num_cameras; }},
      {{"fps", "frame rate (Hz)"}, [](O& o) -> Field { return &o.fps; }},
      {{"seconds", "length of the take (s)"}, [](O& o) -> Field { return &o.seconds; }},
      {{"scene", "performer, wand_wave or floor_frame"}, [](O& o) -> Field { return &o.scene; }},
      {{"motion", "motion clip of the performers"}, [](O& o) -> Field { return &o.motion; }},
      {{"marker_set", "marker set worn (built-in name or .toml)"},
       [](O& o) -> Field { return &o.marker_set; }},
      {{"performers", "0: the clip's own number of dancers; 1 or 2"},
       [](O& o) -> Field { return &o.performers; }},
      {{"wand", "wand of the wand_wave scene"}, [](O& o) -> Field { return &o.wand; }},
      {{"floor_frame", "floor frame of the floor_frame scene"},
       [](O& o) -> Field { return &o.floor_frame; }},
      {{"floor_frame_x_mm", "where the floor frame lies: x (mm)"},
       [](O& o) -> Field { return &o.floor_frame_x_mm; }},
      {{"floor_frame_y_mm", "where the floor frame lies: y (mm)"},
       [](O& o) -> Field { return &o.floor_frame_y_mm; }},
      {{"floor_frame_yaw_deg", "the floor frame's turn about the vertical (deg)"},
       [](O& o) -> Field { return &o.floor_frame_yaw_deg; }},
      {{"seed", "seeds everything"}, [](O& o) -> Field { return &o.seed; }},
      {{"camera_width", "image width of every camera (px)"},
       [](O& o) -> Field { return &o.rig.width; }},
      {{"camera_height", "image height of every camera (px)"},
       [](O& o) -> Field { return &o.rig.height; }},
      {{"focal_px", "nominal focal length of the cameras (px; each varies by +-2 %)"},
       [](O& o) -> Field { return &o.rig.focal_px; }},
      {{"realtime", "1: deliver frames at the wall-clock rate"},
       [](O& o) -> Field { return &o.realtime; }},
      {{"empty_volume", "1: nobody in the volume (for learning masks)"},
       [](O& o) -> Field { return &o.empty_volume; }},
      // Timing.
      {{"sync", "trigger (hardware-synchronous exposures) or free_run (each camera on its own)"},
       [](O& o) -> Field { return &o.sync; }},
      {{"exposure_us", "exposure = strobe flash (us); motion blurs over it; 0: none"},
       [](O& o) -> Field { return &o.exposure_us; }},
      {{"trigger_delay_spread_us", "spread of the cameras' fixed trigger delays (us)"},
       [](O& o) -> Field { return &o.trigger_delay_spread_us; }},
      {{"trigger_jitter_us", "jitter of each exposure start (us, sigma)"},
       [](O& o) -> Field { return &o.trigger_jitter_us; }},
      {{"clock_offset_max_us", "device clock offsets, uniform in +- (us)"},
       [](O& o) -> Field { return &o.clock_offset_max_us; }},
      {{"clock_drift_ppm", "device clock rate errors, uniform in +- (ppm)"},
       [](O& o) -> Field { return &o.clock_drift_ppm; }},
      {{"clock_jitter_us", "timestamp jitter (us, sigma)"},
       [](O& o) -> Field { return &o.clock_jitter_us; }},
      {{"drop_probability", "chance that a camera drops a frame"},
       [](O& o) -> Field { return &o.drop_probability; }},
      // The performers.
      {{"soft_tissue", "1: markers move on the skin against the bone"},
       [](O& o) -> Field { return &o.soft_tissue.enabled; }},
      {{"soft_tissue_max_mm", "largest soft-tissue offset of a marker (mm)"},
       [](O& o) -> Field { return &o.soft_tissue.max_offset_mm; }},
      {{"worn_fraction", "share of worn markers (dimmer, scuffed)"},
       [](O& o) -> Field { return &o.wear.worn_fraction; }},
      {{"glints", "sequins per performer that glint"},
       [](O& o) -> Field { return &o.glints_per_performer; }},
      // The sensor.
      {{"shot_noise", "1: Poisson noise of the photo-electrons"},
       [](O& o) -> Field { return &o.render.sensor.shot_noise; }},
      {{"fixed_pattern", "1: DSNU and PRNU"},
       [](O& o) -> Field { return &o.render.sensor.fixed_pattern; }},
      {{"hot_pixel_fraction", "share of hot pixels"},
       [](O& o) -> Field { return &o.render.sensor.hot_pixel_fraction; }},
      {{"read_noise_e", "temporal dark noise (electrons)"},
       [](O& o) -> Field { return &o.render.sensor.read_noise_e; }},
      {{"analog_gain", "analog gain (the 8-bit output spans full_well / gain electrons)"},
       [](O& o) -> Field { return &o.render.sensor.analog_gain; }},
      {{"vignetting", "1: lens and strobe fall off towards the image corners"},
       [](O& o) -> Field { return &o.render.vignetting.enabled; }},
      {{"corner_illumination", "lens relative illumination at the image corner"},
       [](O& o) -> Field { return &o.render.vignetting.corner_relative_illumination; }},
      {{"background_dn", "scene background above black at the image centre (grey levels)"},
       [](O& o) -> Field { return &o.render.background_dn; }},
      {{"extra_read_noise_dn", "extra flat Gaussian noise (grey levels)"},
       [](O& o) -> Field { return &o.render.extra_read_noise_dn; }},
      // Markers and the scene in the image.
      {{"marker_peak", "grey level of an on-axis marker at the reference depth"},
       [](O& o) -> Field { return &o.render.marker_peak; }},
      {{"brightness_exponent", "marker level ~ depth^-exponent (2: inverse square)"},
       [](O& o) -> Field { return &o.render.brightness_exponent; }},
      {{"blur_sigma_px", "optical blur (px, sigma)"},
       [](O& o) -> Field { return &o.render.blur_sigma_px; }},
      {{"partial_occlusion", "1: per-pixel occlusion by the body and nearer markers"},
       [](O& o) -> Field { return &o.render.partial_occlusion; }},
      {{"strays", "static stray reflections per camera"},
       [](O& o) -> Field { return &o.render.strays_per_camera; }},
      {{"strobes", "1: the other cameras' strobe rings in view"},
       [](O& o) -> Field { return &o.render.strobes.in_view; }},
      {{"floor_reflections", "1: the floor mirrors markers and strobes"},
       [](O& o) -> Field { return &o.render.floor.enabled; }},
      {{"floor_reflectance", "floor reflectance at normal incidence"},
       [](O& o) -> Field { return &o.render.floor.normal_reflectance; }},
  };
  return entries;
}

std::string KnownNames() {
  std::string known;
  for (const Entry& e : Entries()) known += (known.empty() ? "" : ", ") + e.key.name;
  return known;
}

std::string DoubleText(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace

const std::vector<SimOptionKey>& SimOptionKeys() {
  static const std::vector<SimOptionKey> keys = [] {
    std::vector<SimOptionKey> out;
    for (const Entry& e : Entries()) out.push_back(e.key);
    return out;
  }();
  return keys;
}

Status ApplySimOption(const std::string& key, const std::string& value, SimWorldOptions* options) {
  for (const Entry& e : Entries()) {
    if (e.key.name != key) continue;
    const auto bad = [&](const char* what) {
      return Status::Error("sim: option '" + key + "': '" + value + "' is not " + what);
    };
    const auto parse_bool = [&](bool* out) {
      if (value == "1" || value == "true") {
        *out = true;
      } else if (value == "0" || value == "false") {
        *out = false;
      } else {
        return false;
      }
      return true;
    };
    if (!e.field) {  // "ideal"
      bool ideal = false;
      if (!parse_bool(&ideal)) return bad("0 or 1");
      if (ideal) *options = options->Ideal();
      return Status::Ok();
    }
    const Field field = e.field(*options);
    const char* begin = value.data();
    const char* end = value.data() + value.size();
    if (auto* d = std::get_if<double*>(&field)) {
      double parsed = 0.0;
      const auto [ptr, ec] = std::from_chars(begin, end, parsed);
      if (value.empty() || ec != std::errc() || ptr != end) return bad("a number");
      **d = parsed;
    } else if (auto* i = std::get_if<int*>(&field)) {
      int parsed = 0;
      const auto [ptr, ec] = std::from_chars(begin, end, parsed);
      if (value.empty() || ec != std::errc() || ptr != end) return bad("a whole number");
      **i = parsed;
    } else if (auto* u = std::get_if<uint64_t*>(&field)) {
      uint64_t parsed = 0;
      const auto [ptr, ec] = std::from_chars(begin, end, parsed);
      if (value.empty() || ec != std::errc() || ptr != end) return bad("a whole number >= 0");
      **u = parsed;
    } else if (auto* b = std::get_if<bool*>(&field)) {
      if (!parse_bool(*b)) return bad("0 or 1");
    } else if (auto* s = std::get_if<std::string*>(&field)) {
      **s = value;
    }
    return Status::Ok();
  }
  return Status::Error("sim: unknown option '" + key + "' (known: " + KnownNames() + ")");
}

std::string SimOptionText(const std::string& key, const SimWorldOptions& options) {
  SimWorldOptions copy = options;
  for (const Entry& e : Entries()) {
    if (e.key.name != key || !e.field) continue;
    const Field field = e.field(copy);
    if (auto* d = std::get_if<double*>(&field)) return DoubleText(**d);
    if (auto* i = std::get_if<int*>(&field)) return std::to_string(**i);
    if (auto* u = std::get_if<uint64_t*>(&field)) return std::to_string(**u);
    if (auto* b = std::get_if<bool*>(&field)) return **b ? "1" : "0";
    if (auto* s = std::get_if<std::string*>(&field)) return **s;
  }
  return "";
}

}  // namespace mocap::sim
