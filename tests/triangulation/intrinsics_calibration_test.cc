// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/intrinsics_calibration (in progress).
#include "triangulation/intrinsics_calibration.h"
