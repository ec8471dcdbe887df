// SPDX-License-Identifier: Apache-2.0
// Stub: implementation in progress (see raw_store.h).
#include "acquisition/raw_store.h"
