# Sourced at the start of a device command (`source tools/device/prelude.sh && ...`): installs
# the carried wheels of .device/whl into /tmp/site once per machine and, when every part of
# the warp bundle (tools/device/warp_bundle.sh) is under /tmp/warp-parts, unpacks warp-lang
# there too; keeps MuJoCo Warp's kernels built ahead of time (.device/warp_kernels.tar.gz,
# tools/device/warp_kernels.sh) under /tmp/warp-kernels, for experiments/device_suite.sh to copy
# into a visit's Warp cache; puts /tmp/site and the repo on the path. DEVICE_SITE / DEVICE_PARTS
# / DEVICE_KERNELS move those folders (tests).
_site=${DEVICE_SITE:-/tmp/site}
_parts=${DEVICE_PARTS:-/tmp/warp-parts}
_kernels=${DEVICE_KERNELS:-/tmp/warp-kernels}
if [ -d .device-w0 ] || [ -d .device-w1 ]; then
  for d in .device-w*; do [ -d "$d" ] && DEVICE_PARTS=$_parts bash tools/device/warp_part.sh "${d#.device-w}"; done
fi
if [ ! -f "$_site/.staged" ]; then
  # Installed, then imported once: a mismatched pair (mujoco 4.1.0 beside mujoco-core 4.0.1,
  # staged 2026-12-14) fails every later command at `import mujoco`.
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target "$_site" .device/whl/*.whl || return 1
  if ! PYTHONPATH="$_site" python3 -c "import mujoco, mujoco.mjx"; then
    echo "the wheels of .device/whl do not import together (ls .device/whl; keep mujoco and" \
         "mujoco-core on one version): stage again" >&2
    return 1
  fi
  touch "$_site/.staged"
fi
if [ -f .device/warp_kernels.tar.gz ] && [ ! -f "$_kernels/.unpacked" ]; then
  mkdir -p "$_kernels" && tar xzf .device/warp_kernels.tar.gz -C "$_kernels" \
    && touch "$_kernels/.unpacked" \
    && echo "warp kernels built ahead of time: $(find "$_kernels" -mindepth 2 -maxdepth 2 -type d | wc -l) modules"
elif [ ! -f "$_kernels/.unpacked" ]; then
  echo "no warp kernels built ahead of time in .device (tools/device/warp_kernels.sh): each job" \
       "compiles Warp's modules on the GPU (145-155 s a job, session 52)"
fi
if [ -f .device/warp_bundle ] && [ ! -f "$_site/.warp" ]; then
  parts=$(sed -n 's/^parts=//p' .device/warp_bundle)
  if [ "$(ls "$_parts" 2>/dev/null | wc -l)" = "$parts" ]; then
    cat $(ls "$_parts"/part* | sort -V) > "$_parts.tar.xz"
    if [ "$(md5sum "$_parts.tar.xz" | cut -d' ' -f1)" = "$(sed -n 's/^md5=//p' .device/warp_bundle)" ]; then
      tar xJf "$_parts.tar.xz" -C "$_site" && touch "$_site/.warp" && rm -f "$_parts.tar.xz" \
        && echo "warp-lang installed"
    else
      echo "warp bundle parts do not match .device/warp_bundle; stage again" >&2
    fi
  else
    echo "warp bundle: $(ls "$_parts" 2>/dev/null | wc -l) of $parts parts here (no warp yet)"
  fi
fi
export PYTHONPATH="$_site:$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
