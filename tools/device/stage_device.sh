#!/bin/bash
# Stage everything the GPU machine needs, in one command, at the versions every device figure
# since session 4 ran under (mujoco / mujoco-core 4.0.1, mujoco-mjx 3.17.0, warp-lang 1.18.0):
# ../shared/device/stage.sh with those pins, then tools/device/warp_bundle.sh (warp in parts that
# fill each call's 64 MiB beside the tree; it prints the carry of each call: four calls with a
# tree of 34 MB, session 42).
# Run from the project root on this machine (about 5 min: xz -9e of warp). Override the pins
# with DEVICE_MUJOCO / DEVICE_MJX / WARP_VERSION (keep mujoco and mujoco-core on one version:
# a mismatched pair fails `import mujoco`, session 12). Why pinned: on 2026-12-17 an unpinned
# stage fetched mujoco-mjx 4.1.0, whose [warp] extra wants warp-lang 1.19.0, while the staged
# warp stays at 1.18.0; the device's figures compare across sessions only on one version set.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
mujoco=${DEVICE_MUJOCO:-4.0.1}
mjx=${DEVICE_MJX:-3.17.0}
export WARP_VERSION=${WARP_VERSION:-1.18.0}
rm -rf .device/whl
# packages.txt's unpinned mujoco entries left out (SKIP matches pinned extras of those names
# too, so the pinned set is fetched here, not passed to stage.sh)
SKIP="mujoco mujoco-core mujoco-mjx" bash ../shared/device/stage.sh --warp
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform any -d .device/whl \
  "mujoco==$mujoco" "mujoco-core==$mujoco" "mujoco-mjx==$mjx"
# The physics step's Warp kernels, built here for the GPU (into .device/, before its size sets
# the bundle's parts); a failure only leaves the GPU to build them as before
bash tools/device/warp_kernels.sh || echo "no warp kernels built ahead of time (the GPU builds them)" >&2
bash tools/device/warp_bundle.sh
ls .device/whl
