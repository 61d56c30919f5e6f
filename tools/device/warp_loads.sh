#!/bin/bash
# What MuJoCo Warp's module loads in each log cost: "<log>: warp modules: N loaded from the
# cache, M compiled (S s)", from Warp's "Module <name> <hash> load on device ... took <ms> ms
# (cached|compiled)" lines (experiments/device_suite.sh prints it for each agent log, so a visit
# shows whether the kernels built ahead of time, tools/device/warp_kernels.sh, were used).
for log in "$@"; do
  [ -f "$log" ] || continue
  awk -v name="$log" '
    /^Module .* load on device .* took [0-9.]+ ms/ {
      if ($0 ~ /\(cached\)/) cached++
      else if ($0 ~ /\(compiled\)/) { compiled++; for (i = 1; i < NF; i++) if ($i == "took") ms += $(i + 1) }
    }
    END { printf "%s: warp modules: %d loaded from the cache, %d compiled (%.0f s)\n",
                 name, cached, compiled, ms / 1000 }' "$log"
done
