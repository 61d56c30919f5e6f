"""tools/device/warp_kernels.py: the physics step's Warp modules, traced and built with no GPU."""

import os
import subprocess
import sys
import tarfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOOL = os.path.join(ROOT, "tools", "device", "warp_kernels.py")

pytest.importorskip("warp")


def _tool(*args):
  env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false")
  return subprocess.run([sys.executable, TOOL] + list(args), cwd=ROOT, env=env,
                        capture_output=True, text=True, timeout=300)


def test_the_traced_step_launches_the_solver_collision_and_bridge_modules(tmp_path):
  proc = _tool("--out=%s" % (tmp_path / "unused.tar.gz"), "--list")
  assert proc.returncode == 0, proc.stderr[-2000:]
  assert "modules of one env step" in proc.stdout
  rows = [line.split() for line in proc.stdout.splitlines()]
  names = [r[1] for r in rows if len(r) == 2 and r[0].isdigit() and r[1].startswith("wp_")]
  assert len(names) >= 30
  for part in ("mujoco_warp._src.solver_", "mujoco_warp._src.smooth_", "ccd_kernel",
               "_nxn_broadphase", "mujoco.mjx.warp.ffi_"):
    assert any(part in n for n in names), part
  # the broadphase module at the block size it is launched with and at 256 (EXTRA_BLOCK_DIMS)
  assert sum("_nxn_broadphase" in n for n in names) == 2
  assert not (tmp_path / "unused.tar.gz").exists()


def test_a_module_compiles_for_sm90_into_a_kernel_cache_tarball(tmp_path):
  out = tmp_path / "kernels.tar.gz"
  proc = _tool("--out=%s" % out, "--arch=90", "--only=_solve_done")
  assert proc.returncode == 0, proc.stderr[-2000:]
  with tarfile.open(out) as tar:
    names = sorted(tar.getnames())
  import warp  # pylint: disable=import-outside-toplevel
  assert len(names) == 2, names
  version, module, cubin = next(n for n in names if n.endswith(".cubin")).split("/")
  assert version == warp.__version__ and module.startswith("wp__solve_done")
  assert cubin == module + ".sm90.cubin"
  assert any(n.endswith("/" + module + ".meta") for n in names)
  assert not any(n.endswith(".cu") for n in names)   # sources stay behind


def test_a_filter_that_matches_nothing_fails(tmp_path):
  proc = _tool("--out=%s" % (tmp_path / "k.tar.gz"), "--only=no_such_module")
  assert proc.returncode == 1
  assert "no module's name has" in proc.stderr
