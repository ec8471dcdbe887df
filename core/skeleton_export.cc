// SPDX-License-Identifier: Apache-2.0
// Placeholder: being written.
#include "core/skeleton_export.h"
