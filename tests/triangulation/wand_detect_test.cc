// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/wand_detect (in progress).
#include "triangulation/wand_detect.h"
