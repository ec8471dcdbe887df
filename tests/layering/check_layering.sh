#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Checks the layering of docs/ARCHITECTURE.md on the sources: which folder may include which.
set -u
root="${1:?usage: check_layering.sh SOURCE_DIR}"
cd "$root" || exit 2
status=0
check() {  # check FOLDER "allowed folders..."
  local folder="$1" allowed="$2"
  while IFS= read -r line; do
    local file="${line%%:*}" included
    included=$(sed -E 's/.*#include "([a-z_]+)\/.*/\1/' <<<"$line")
    if [[ " $folder $allowed " != *" $included "* ]]; then
      echo "layering: $file includes $included/ (a $folder/ file may use: $folder $allowed)"
      status=1
    fi
  done < <(grep -rnE '^#include "(core|acquisition|triangulation|firmware_sim|apps)/' "$folder" \
             --include='*.h' --include='*.cc' || true)
}
check core ""
check triangulation "core"
check acquisition "core"
check firmware_sim "core acquisition"
if [ "$status" -eq 0 ]; then echo "layering: ok"; fi
exit "$status"
