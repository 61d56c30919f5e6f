# Sourced at the start of a device command (`source tools/device/prelude.sh && ...`): installs
# the carried wheels of .device/whl into /tmp/site once per machine and, when every part of
# the warp bundle (tools/device/warp_bundle.sh) is under /tmp/warp-parts, unpacks warp-lang
# there too; puts /tmp/site and the repo on the path.
if [ -d .device-w0 ] || [ -d .device-w1 ]; then
  for d in .device-w*; do [ -d "$d" ] && bash tools/device/warp_part.sh "${d#.device-w}"; done
fi
if [ ! -f /tmp/site/.staged ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site .device/whl/*.whl && touch /tmp/site/.staged || return 1
fi
if [ -f .device/warp_bundle ] && [ ! -f /tmp/site/.warp ]; then
  parts=$(sed -n 's/^parts=//p' .device/warp_bundle)
  if [ "$(ls /tmp/warp-parts 2>/dev/null | wc -l)" = "$parts" ]; then
    cat $(ls /tmp/warp-parts/part* | sort -V) > /tmp/warp_bundle.tar.xz
    if [ "$(md5sum /tmp/warp_bundle.tar.xz | cut -d' ' -f1)" = "$(sed -n 's/^md5=//p' .device/warp_bundle)" ]; then
      tar xJf /tmp/warp_bundle.tar.xz -C /tmp/site && touch /tmp/site/.warp && echo "warp-lang installed"
    else
      echo "warp bundle parts do not match .device/warp_bundle; stage again" >&2
    fi
  else
    echo "warp bundle: $(ls /tmp/warp-parts 2>/dev/null | wc -l) of $parts parts here (no warp yet)"
  fi
fi
export PYTHONPATH="/tmp/site:$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
