// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/floor_calibration (in progress).
#include "triangulation/floor_calibration.h"
