// SPDX-License-Identifier: Apache-2.0
// Placeholder: being written.
#include "triangulation/skeleton_fit.h"
