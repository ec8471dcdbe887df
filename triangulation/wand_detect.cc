// SPDX-License-Identifier: Apache-2.0
// Stub: implementation in progress (see wand_detect.h).
#include "triangulation/wand_detect.h"
