#!/bin/bash
# Repack the staged warp-lang wheel (../shared/device/stage.sh --warp: .device-w0..3) into a
# 2-part bundle for the GPU machine: the installed tree (warp/, warp_lang-*.dist-info) without
# warp-clang.so (the CPU JIT; warp runs without it, CUDA kernels go through NVRTC in warp.so),
# examples and tests, as tar.xz (~79 MB instead of the wheel's 149 MB) in two parts (30 + 49 MB),
# so one device call can carry .device/ (the other wheels, ~18 MB) plus part 0, the next part 1.
# Run from the project root on this machine (xz -9e takes ~4 min on 2 cores).
# Writes .device-w0/part0, .device-w1/part1 and .device/warp_bundle (parts, md5 of the bundle).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
whl=/tmp/$(cat .device/warp_wheel_name)
[ -f "$whl" ] || cat .device-w0/part0 .device-w1/part1 .device-w2/part2 .device-w3/part3 > "$whl"
[ "$(md5sum "$whl" | cut -d' ' -f1)" = "$(cat .device/warp_wheel_md5)" ] || { echo "wheel md5 mismatch" >&2; exit 1; }
tmp=$(mktemp -d)
python3 -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$whl" "$tmp/site"
rm -rf "$tmp/site/warp/bin/warp-clang.so" "$tmp/site/warp/examples" "$tmp/site/warp/tests"
(cd "$tmp/site" && tar cf - warp warp_lang-*.dist-info) | xz -9e -T2 > "$tmp/bundle.tar.xz"
size=$(stat -c %s "$tmp/bundle.tar.xz")
rm -rf .device-w0 .device-w1 .device-w2 .device-w3
mkdir -p .device-w0 .device-w1
# Part 0 travels beside .device/ (about 18 MB) and the tree, part 1 beside the tree only (.device/
# stays on the warm machine), so part 0 is the smaller: $PART0_BYTES (default 30 MB since session
# 25, when the tree reached 14.3 MiB; with 30 + 49 MB both calls have room for a tree of about
# 17 MiB; an even split of 39.6 MB each put call 1 over 64 MiB once the tree reached 9.5 MB).
part0=${PART0_BYTES:-30000000}
[ "$part0" -lt "$size" ] || part0=$(( (size + 1) / 2 ))
head -c "$part0" "$tmp/bundle.tar.xz" > .device-w0/part0
tail -c +$(( part0 + 1 )) "$tmp/bundle.tar.xz" > .device-w1/part1
printf "parts=2\nmd5=%s\n" "$(md5sum "$tmp/bundle.tar.xz" | cut -d' ' -f1)" > .device/warp_bundle
rm -rf "$tmp"
ls -la .device-w0 .device-w1; cat .device/warp_bundle
