"""Build MuJoCo Warp's CUDA kernels for the basket cell here, on a machine with no GPU.

  PYTHONPATH=<site with the device's mujoco, mujoco-mjx, warp-lang>:. \
    python3 tools/device/warp_kernels.py --out=.device/warp_kernels.tar.gz --arch=90

A fresh GPU machine spends the start of a visit compiling the Warp modules of one physics step
before the first chunk (session 40, H100: 39 modules in 138 s, the convex collision kernel alone
51 s). Warp's NVRTC runs without a GPU, and a module's cache name depends only on its
code and options, so the same binaries can be built here: trace one `mujoco_warp.step` of the
env's own model (`sim.scene.build_mj_model` with `sim.env.default_config()`'s solver settings)
with `wp.launch` recorded instead of run, then compile each launched module (at the block size
it was launched with) for `--arch` into a Warp kernel cache, as `<version>/wp_<module>_<hash>/
*.sm<arch>.cubin` and `.meta`. On the GPU, with that cache under WARP_CACHE_PATH, Warp loads
them as "(cached)". A module the GPU asks for that is not here (another model or solver
setting, other versions) it compiles as before: a miss costs nothing but the build.

Run it with the device's versions (tools/device/warp_kernels.sh installs them for this machine's
Python): a kernel's hash changes with the mujoco-mjx and warp-lang versions, and with the scene
and solver settings, so build again after changing those.
"""

import argparse
import math
import os
import sys
import tarfile
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
  sys.path.append(ROOT)

# The GPU runs some modules at a block size the traced step does not launch them with
# (session 40's log: the broadphase module at 256 as well as 128).
EXTRA_BLOCK_DIMS = {"_nxn_broadphase": (256,)}


def traced_modules(num_worlds: int = 1):
  """{(module name, block_dim): warp Module} of the kernels one env step launches on a GPU."""
  import warp as wp  # pylint: disable=import-outside-toplevel
  from warp._src import context as wp_context  # pylint: disable=import-outside-toplevel
  wp.config.quiet = True
  wp.init()
  from mujoco.mjx.third_party import mujoco_warp as mjw  # pylint: disable=import-outside-toplevel
  import mujoco.mjx.warp.ffi  # noqa: F401  pylint: disable=import-outside-toplevel,unused-import
  from repmatters.sim import env as env_lib  # pylint: disable=import-outside-toplevel
  from repmatters.sim import scene  # pylint: disable=import-outside-toplevel

  recorded = {}

  def launch(kernel, dim=None, inputs=(), outputs=(), *args, block_dim=None, **kwargs):
    del inputs, outputs, args, kwargs
    dims = [dim] if isinstance(dim, int) else list(dim or [])
    if math.prod(dims) == 0:   # warp returns before loading the module of an empty launch
      return
    # a CUDA launch's block size: the one asked for, else 256 (warp's _resolve_launch_block_dim)
    recorded[(kernel.module.name, block_dim if block_dim and block_dim > 0 else 256)] = (
        kernel.module)

  def launch_tiled(kernel, dim=None, inputs=(), outputs=(), *args, block_dim=None, **kwargs):
    dims = [dim] if isinstance(dim, int) else list(dim or [])
    launch(kernel, dims + [block_dim or 256], inputs, outputs, *args, block_dim=block_dim,
           **kwargs)

  def capture_while(condition, while_body, **kwargs):   # the body once: nothing runs here
    del condition
    while_body(**kwargs)

  def capture_if(condition, on_true=None, on_false=None, **kwargs):
    del condition
    for branch in (on_true, on_false):
      if branch is not None:
        branch(**kwargs)

  saved = {}
  for holder in (wp, wp_context):
    for name, fake in (("launch", launch), ("launch_tiled", launch_tiled),
                       ("capture_while", capture_while), ("capture_if", capture_if)):
      if hasattr(holder, name):
        saved[(holder, name)] = getattr(holder, name)
        setattr(holder, name, fake)
  try:
    c = env_lib.default_config()
    mjm = scene.build_mj_model(c.timestep, c.solver_iterations, c.ls_iterations, c.impratio)
    with wp.ScopedDevice("cpu"):
      m = mjw.put_model(mjm)
      d = mjw.make_data(mjm, nworld=num_worlds, naconmax=c.naconmax, njmax=c.njmax)
      mjw.step(m, d)
  finally:
    for (holder, name), fn in saved.items():
      setattr(holder, name, fn)
  ffi = wp_context.get_module("mujoco.mjx.warp.ffi")   # MJX's own kernels (its JAX bridge)
  recorded[(ffi.name, 256)] = ffi
  for (name, _), module in list(recorded.items()):
    for prefix, dims in EXTRA_BLOCK_DIMS.items():
      if name.startswith(prefix):
        for bd in dims:
          recorded.setdefault((name, bd), module)
  return recorded


def compile_modules(modules, arch: int, log=print):
  """Compiles each (name, block_dim) -> module for sm_`arch` (cubin) into warp's kernel cache
  (WARP_CACHE_PATH / <warp version>); returns the module directories' names."""
  import warp as wp  # pylint: disable=import-outside-toplevel
  names = []
  for (_, block_dim), module in sorted(modules.items(), key=lambda kv: kv[0]):
    t = time.time()
    module.get_module_hash(block_dim)
    options = module.resolve_options(wp.config, block_dim=block_dim)
    module._compile(None, output_arch=arch, use_ptx=False, options=options)  # pylint: disable=protected-access
    names.append(module.get_module_identifier(block_dim))
    log("compiled in %5.1f s: %s (block_dim %d)" % (time.time() - t, names[-1], block_dim))
  return names


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("--out", required=True, help="the tarball to write (.tar.gz)")
  parser.add_argument("--arch", type=int, default=90, help="CUDA arch (90: H100 / H200)")
  parser.add_argument("--list", action="store_true", help="list the modules; compile nothing")
  parser.add_argument("--only", default="", help="compile only the modules whose name has this")
  args = parser.parse_args(argv)
  with tempfile.TemporaryDirectory() as cache:
    os.environ["WARP_CACHE_PATH"] = cache   # read when warp initialises
    import repmatters  # noqa: F401  pylint: disable=import-outside-toplevel,unused-import
    import warp as wp  # pylint: disable=import-outside-toplevel
    from importlib import metadata  # pylint: disable=import-outside-toplevel
    versions = ", ".join("%s %s" % (p, metadata.version(p))
                         for p in ("warp-lang", "mujoco", "mujoco-mjx"))
    t0 = time.time()
    modules = traced_modules()
    print("%d modules of one env step (%s), traced in %.1f s"
          % (len(modules), versions, time.time() - t0))
    if args.list:
      for (name, bd), module in sorted(modules.items(), key=lambda kv: kv[0]):
        print(bd, module.get_module_identifier(bd))
      return 0
    if args.only:
      modules = {k: m for k, m in modules.items() if args.only in k[0]}
      if not modules:
        print("no module's name has %r" % args.only, file=sys.stderr)
        return 1
    t0 = time.time()
    names = compile_modules(modules, args.arch)
    root = wp.config.kernel_cache_dir   # <cache>/<warp version>
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with tarfile.open(args.out, "w:gz") as tar:
      for name in names:
        folder = os.path.join(root, name)
        for f in sorted(os.listdir(folder)):
          if f.endswith((".cubin", ".meta")):   # the sources stay behind
            tar.add(os.path.join(folder, f),
                    arcname=os.path.join(os.path.basename(root), name, f))
    print("%d modules compiled for sm_%d in %.0f s: %s (%d bytes)"
          % (len(names), args.arch, time.time() - t0, args.out, os.path.getsize(args.out)))
  return 0


if __name__ == "__main__":
  sys.exit(main())
