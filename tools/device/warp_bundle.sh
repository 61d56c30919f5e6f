#!/bin/bash
# Repack the staged warp-lang wheel (../shared/device/stage.sh --warp: .device-w0..3) into a
# bundle in parts for the GPU machine: the installed tree (warp/, warp_lang-*.dist-info) without
# warp-clang.so (the CPU JIT; warp runs without it, CUDA kernels go through NVRTC in warp.so),
# examples and tests, as tar.xz (~79 MB instead of the wheel's 149 MB), in parts sized to the
# device tool's carry limit (64 MiB a call, the tree that travels included): part 0 beside
# .device/ (~18 MB) in the first call, then full parts, the last beside the visit's main
# command. It prints the carry of each call.
# Run from the project root on this machine (xz -9e takes ~4 min on 2 cores; seconds once the
# bundle is cached under /tmp).
# Writes .device-wK/partK and .device/warp_bundle (part count, md5 of the bundle).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
whl=${TMPDIR:-/tmp}/$(cat .device/warp_wheel_name)
[ -f "$whl" ] || cat .device-w0/part0 .device-w1/part1 .device-w2/part2 .device-w3/part3 > "$whl"
[ "$(md5sum "$whl" | cut -d' ' -f1)" = "$(cat .device/warp_wheel_md5)" ] || { echo "wheel md5 mismatch" >&2; exit 1; }
tmp=$(mktemp -d)
# The compressed bundle is kept under $TMPDIR (/tmp) by the wheel's md5, so a new split takes seconds.
cached=${TMPDIR:-/tmp}/warp_bundle-$(cat .device/warp_wheel_md5).tar.xz
if [ -f "$cached" ]; then
  cp "$cached" "$tmp/bundle.tar.xz"
else
  python3 -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$whl" "$tmp/site"
  rm -rf "$tmp/site/warp/bin/warp-clang.so" "$tmp/site/warp/examples" "$tmp/site/warp/tests"
  (cd "$tmp/site" && tar cf - warp warp_lang-*.dist-info) | xz -9e -T2 > "$tmp/bundle.tar.xz"
  cp "$tmp/bundle.tar.xz" "$cached"
fi
size=$(stat -c %s "$tmp/bundle.tar.xz")
rm -rf .device-w*
# PART_BYTES: the sizes of every part but the last, by hand. Default: what fills each call to
# CARRY_LIMIT_BYTES (the tool's 64 MiB) beside the tree that travels (tracked and untracked,
# not ignored files, measured now) and CARRY_MARGIN_BYTES (3 MB: figures and notes a session adds
# before its visit). Before: four parts of 20 + 20 + 20 + 19 MB (sessions 37-41, five calls with
# .device/'s own; the tree was 33-34 MB), two of 30 + 49 MB (sessions 25-36, tree under 17 MiB).
manual=${PART_BYTES:-${PART0_BYTES:-}}
if [ -n "$manual" ]; then
  sizes=$manual
else
  tree=$( { git ls-files -z; git ls-files -z --others --exclude-standard; } \
          | xargs -0 -r stat -c %s 2>/dev/null | awk '{s += $1} END {print s + 0}')
  device=$(du -sb .device | cut -f1)
  limit=${CARRY_LIMIT_BYTES:-67108864}
  room=$(( limit - tree - ${CARRY_MARGIN_BYTES:-3000000} ))
  if [ "$room" -lt 1000000 ]; then
    echo "the tree ($tree bytes) leaves no room for the warp bundle under the carry limit" >&2
    exit 1
  fi
  if [ $(( tree + device )) -gt "$limit" ]; then
    echo "the tree ($tree bytes) and .device/ ($device bytes) come to more than the carry limit" \
         "in one call: take files out of the tree (git rm; history keeps them)" >&2
    exit 1
  fi
  first=$(( room - device ))   # part 0 beside .device/; none there when .device/ fills the call
  sizes=""; [ "$first" -ge 1000000 ] && sizes=$first || echo "(.device/ alone fills a call)"
  for _ in $(seq $(( size / room + 1 ))); do sizes="$sizes $room"; done
  echo "tree $tree bytes, .device/ $device: parts of at most $room bytes"
fi
offset=0; k=0
for n in $sizes; do
  [ $(( offset + n )) -lt "$size" ] || break
  mkdir -p .device-w$k
  dd if="$tmp/bundle.tar.xz" of=.device-w$k/part$k bs=1M iflag=skip_bytes,count_bytes \
    skip=$offset count="$n" status=none
  offset=$(( offset + n )); k=$(( k + 1 ))
done
if [ $k = 0 ] && [ -n "$manual" ]; then   # by hand, a bundle smaller than part 0: two halves
  half=$(( (size + 1) / 2 )); mkdir -p .device-w0
  head -c "$half" "$tmp/bundle.tar.xz" > .device-w0/part0; offset=$half; k=1
fi
mkdir -p .device-w$k
tail -c +$(( offset + 1 )) "$tmp/bundle.tar.xz" > .device-w$k/part$k
printf "parts=%d\nmd5=%s\n" $(( k + 1 )) "$(md5sum "$tmp/bundle.tar.xz" | cut -d' ' -f1)" > .device/warp_bundle
rm -rf "$tmp"
ls -la .device-w*; cat .device/warp_bundle
# The carries, one call each (back to back: a warm machine is released after 30 s idle)
j=0; c=1
if [ -z "$manual" ] && [ "$first" -ge 1000000 ]; then
  plan="[\".device\", \".device-w0\"]"
  j=1
else
  plan="[\".device\"]"
fi
echo "call $c: carry $plan$([ $j -gt $k ] && echo " beside the visit's main command")"
for (( c = 2; j <= k; j++, c++ )); do
  echo "call $c: carry [\".device-w$j\"]$([ $j = $k ] && echo " beside the visit's main command")"
done
