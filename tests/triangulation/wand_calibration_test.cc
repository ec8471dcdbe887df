// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/wand_calibration (in progress).
#include "triangulation/wand_calibration.h"
