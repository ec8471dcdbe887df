// SPDX-License-Identifier: Apache-2.0
// WriteC3d: exports a MarkerTake as a C3D file (Intel byte order, IEEE float point data).
#pragma once

#include <string>

#include "core/marker_take.h"
#include "core/status.h"

namespace mocap {

struct C3dWriteOptions {
  // POINT:UNITS. The take is in mm; other units are not converted, so only "mm" is accepted now.
  std::string units = "mm";
  // Residual resolution in mm per residual count: the residual byte holds
  // round(residual_mm / residual_scale) (1..255), so the largest storable residual is
  // 255 * residual_scale. Written as POINT:SCALE = -residual_scale (negative: float data).
  float residual_scale = 0.01f;
  std::string company = "mocap";   // MANUFACTURER:COMPANY.
  std::string software = "mocap";  // MANUFACTURER:SOFTWARE.
  std::string software_version;    // MANUFACTURER:VERSION_LABEL (omitted when empty).

  Status Check() const;
};

// Writes `take` to `path` as C3D ("The C3D File Format User Guide", C3D.org):
// - header block 1, parameter section from block 2 (processor type 84, Intel), 3D data after it;
// - groups POINT (USED, SCALE, RATE, DATA_START, FRAMES, LONG_FRAMES, LABELS, DESCRIPTIONS,
//   UNITS, X_SCREEN, Y_SCREEN), ANALOG with no channels (USED 0, RATE 0, GEN_SCALE 1, empty
//   SCALE, OFFSET, LABELS, DESCRIPTIONS and UNITS, FORMAT "SIGNED", BITS 16), TRIAL
//   (ACTUAL_START_FIELD, ACTUAL_END_FIELD as two 16-bit words, low word first, for takes beyond
//   65535 frames; CAMERA_RATE) and MANUFACTURER (COMPANY, SOFTWARE, VERSION_LABEL);
// - more than 255 points as Vicon, ezc3d and btk expect: LABELS holds points 1-255, LABELS2
//   points 256-510 and so on (DESCRIPTIONS, DESCRIPTIONS2 ... likewise); POINT:USED and header
//   word 2 hold the count as an unsigned 16-bit value (up to 65535);
// - per frame and point four IEEE floats: X Y Z (mm) and the residual word, whose integer value
//   is (camera_mask & 0x7F) << 8 | residual_count. The spec reserves count 0 for points that were
//   computed rather than measured, so a measured residual is clamped to 1..255; a valid sample
//   with camera_mask == 0 (gap-filled, not measured) is written as word 0. Only cameras 0..6 fit
//   the 7-bit mask. An invalid sample is X = Y = Z = 0 with the word -1.
// The file appears complete or not at all (written to PATH.tmp, fsynced, renamed).
// Descriptions longer than 32 characters are cut to 32 (the width C3D readers expect).
// Errors: the take or options fail Check(); a label is empty, longer than 32 characters, not
// printable ASCII or duplicated; more than 65535 points, or so many that the parameter section
// passes its 255-block limit (about 20000 points with 5-character labels and no descriptions);
// the path cannot be written (the message names it).
Status WriteC3d(const std::string& path, const MarkerTake& take, const C3dWriteOptions& options);

}  // namespace mocap
