// SPDX-License-Identifier: Apache-2.0
// Tests of acquisition/raw_store (in progress).
#include "acquisition/raw_store.h"
