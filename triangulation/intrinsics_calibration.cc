// SPDX-License-Identifier: Apache-2.0
// Stub: implementation in progress (see intrinsics_calibration.h).
#include "triangulation/intrinsics_calibration.h"
