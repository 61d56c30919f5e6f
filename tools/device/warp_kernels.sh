#!/bin/bash
# Build the GPU's MuJoCo Warp kernels here (tools/device/warp_kernels.py) at the device's
# versions, into .device/warp_kernels.tar.gz (~2 MB; call 1 carries it with .device/, the
# prelude keeps it under /tmp/warp-kernels, and experiments/device_suite.sh copies it into the
# visit's WARP_CACHE_PATH). About 2 min: the wheels of mujoco / mujoco-core / mujoco-mjx for
# this machine's Python (pip download), warp-lang from the staged wheel or bundle, then NVRTC.
# Run from the project root after ../shared/device/stage.sh --warp (tools/device/stage_device.sh
# calls it before warp_bundle.sh). Pins: DEVICE_MUJOCO / DEVICE_MJX as stage_device.sh's;
# WARP_ARCH (90: H100 / H200).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
mujoco=${DEVICE_MUJOCO:-4.0.1}
mjx=${DEVICE_MJX:-3.17.0}
site=${TMPDIR:-/tmp}/warp-kernels-site
rm -rf "$site"; mkdir -p "$site/whl"
python3 -m pip download -q --no-deps --only-binary=:all: -d "$site/whl" \
  "mujoco==$mujoco" "mujoco-core==$mujoco" "mujoco-mjx==$mjx" 2>&1 | grep -v "^WARNING" || true
# (the greps only drop pip's warnings; a download that failed stops here, not at an import)
for w in mujoco-"$mujoco" mujoco_core-"$mujoco" mujoco_mjx-"$mjx"; do
  compgen -G "$site/whl/$w-*.whl" > /dev/null || { echo "pip download of mujoco / mujoco-core $mujoco and mujoco-mjx $mjx gave no $w wheel" >&2; exit 1; }
done
python3 -m pip install -q --no-deps --no-compile --target "$site/lib" "$site"/whl/*.whl 2>&1 \
  | grep -v "^WARNING" || true
# warp-lang: the wheel stage.sh left in $TMPDIR, else the bundle of warp_bundle.sh's parts.
# stage.sh leaves the wheel only as its four raw parts in .device-w0..3 (session 52: on a new
# checkout this script found neither, so the GPU compiled its kernels, 55 s for ccd alone):
# those are joined back into the wheel first.
whl=${TMPDIR:-/tmp}/$(cat .device/warp_wheel_name)
if [ ! -f "$whl" ] && [ -f .device-w3/part3 ]; then   # (bundle parts have these names too)
  cat .device-w0/part0 .device-w1/part1 .device-w2/part2 .device-w3/part3 > "$whl.joined"
  if [ "$(md5sum "$whl.joined" | cut -d' ' -f1)" = "$(cat .device/warp_wheel_md5)" ]; then
    mv "$whl.joined" "$whl"
  else
    rm -f "$whl.joined"
  fi
fi
if [ -f "$whl" ] && [ "$(md5sum "$whl" | cut -d' ' -f1)" = "$(cat .device/warp_wheel_md5)" ]; then
  python3 -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$whl" "$site/lib"
elif [ -f .device/warp_bundle ]; then
  cat $(ls .device-w*/part* | sort -V) > "$site/bundle.tar.xz"
  [ "$(md5sum "$site/bundle.tar.xz" | cut -d' ' -f1)" = "$(sed -n 's/^md5=//p' .device/warp_bundle)" ] \
    || { echo "the warp bundle's parts do not match .device/warp_bundle: stage again" >&2; exit 1; }
  tar xJf "$site/bundle.tar.xz" -C "$site/lib"
else
  echo "no staged warp-lang (run ../shared/device/stage.sh --warp first)" >&2; exit 1
fi
PYTHONPATH="$site/lib:$PWD" python3 tools/device/warp_kernels.py --out=.device/warp_kernels.tar.gz \
  --arch="${WARP_ARCH:-90}" 2>&1 | grep -v -E "Warp CUDA warning|^Warp [0-9]|^   " 
rm -rf "$site"
