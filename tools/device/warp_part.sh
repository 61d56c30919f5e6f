#!/bin/bash
# On the GPU machine: keep part K of the warp bundle (carried as .device-wK) under /tmp.
# With tools/device/warp_bundle.sh's 2 parts: the first call carries [".device", ".device-w0"],
# the next (within the machine's idle release) [".device", ".device-w1"]; prelude.sh installs
# warp once both parts are there.
set -e
parts=${DEVICE_PARTS:-/tmp/warp-parts}
mkdir -p "$parts"
cp ".device-w$1/part$1" "$parts/"
