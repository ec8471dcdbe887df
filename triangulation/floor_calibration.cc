// SPDX-License-Identifier: Apache-2.0
// Stub: implementation in progress (see floor_calibration.h).
#include "triangulation/floor_calibration.h"
