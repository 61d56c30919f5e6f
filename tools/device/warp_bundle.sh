#!/bin/bash
# Repack the staged warp-lang wheel (../shared/device/stage.sh --warp: .device-w0..3) into a
# bundle in parts for the GPU machine: the installed tree (warp/, warp_lang-*.dist-info) without
# warp-clang.so (the CPU JIT; warp runs without it, CUDA kernels go through NVRTC in warp.so),
# examples and tests, as tar.xz (~79 MB instead of the wheel's 149 MB) in parts (default four, 20 +
# 20 + 20 + 19 MB; sessions 25 to 39: two, 30 + 49 MB), each carried beside the tree in a call of
# its own (.device/, ~18 MB, in the call before).
# Run from the project root on this machine (xz -9e takes ~4 min on 2 cores).
# Writes .device-wK/partK and .device/warp_bundle (part count, md5 of the bundle).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
whl=/tmp/$(cat .device/warp_wheel_name)
[ -f "$whl" ] || cat .device-w0/part0 .device-w1/part1 .device-w2/part2 .device-w3/part3 > "$whl"
[ "$(md5sum "$whl" | cut -d' ' -f1)" = "$(cat .device/warp_wheel_md5)" ] || { echo "wheel md5 mismatch" >&2; exit 1; }
tmp=$(mktemp -d)
# The compressed bundle is kept under /tmp by the wheel's md5, so a new split takes seconds.
cached=/tmp/warp_bundle-$(cat .device/warp_wheel_md5).tar.xz
if [ -f "$cached" ]; then
  cp "$cached" "$tmp/bundle.tar.xz"
else
  python3 -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$whl" "$tmp/site"
  rm -rf "$tmp/site/warp/bin/warp-clang.so" "$tmp/site/warp/examples" "$tmp/site/warp/tests"
  (cd "$tmp/site" && tar cf - warp warp_lang-*.dist-info) | xz -9e -T2 > "$tmp/bundle.tar.xz"
  cp "$tmp/bundle.tar.xz" "$cached"
fi
size=$(stat -c %s "$tmp/bundle.tar.xz")
rm -rf .device-w0 .device-w1 .device-w2 .device-w3
# PART_BYTES: the sizes of every part but the last (PART0_BYTES: part 0's alone, two parts).
# Default: four parts, 20 + 20 + 20 + 19 MB, each carried beside the tree alone (.device/, about
# 18 MB, has a call of its own), room for a tree of about 44 MiB; sessions 37-39 set it by hand
# once the carried study runs of docs/studies made the tree 33 MB, and since session 40 it is the
# default (a stage on a new machine gave two parts, 29 + 47 MB, by the old default). Before:
# sessions 25-36, two parts, 30 + 49 MB, part 0 beside .device/ and the tree (room for a tree of
# about 17 MiB); an even split of 39.6 MB each put call 1 over 64 MiB once the tree reached 9.5 MB.
sizes=${PART_BYTES:-${PART0_BYTES:-20000000 20000000 20000000}}
offset=0; k=0
for n in $sizes; do
  [ $(( offset + n )) -lt "$size" ] || break
  mkdir -p .device-w$k
  dd if="$tmp/bundle.tar.xz" of=.device-w$k/part$k bs=1M iflag=skip_bytes,count_bytes \
    skip=$offset count="$n" status=none
  offset=$(( offset + n )); k=$(( k + 1 ))
done
if [ $k = 0 ]; then   # a bundle smaller than the first size: two even halves
  half=$(( (size + 1) / 2 )); mkdir -p .device-w0
  head -c "$half" "$tmp/bundle.tar.xz" > .device-w0/part0; offset=$half; k=1
fi
mkdir -p .device-w$k
tail -c +$(( offset + 1 )) "$tmp/bundle.tar.xz" > .device-w$k/part$k
printf "parts=%d\nmd5=%s\n" $(( k + 1 )) "$(md5sum "$tmp/bundle.tar.xz" | cut -d' ' -f1)" > .device/warp_bundle
rm -rf "$tmp"
ls -la .device-w*; cat .device/warp_bundle
