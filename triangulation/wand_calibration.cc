// SPDX-License-Identifier: Apache-2.0
// Stub: implementation in progress (see wand_calibration.h).
#include "triangulation/wand_calibration.h"
