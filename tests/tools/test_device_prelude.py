"""tools/device/prelude.sh: the warp bundle travels in two parts and unpacks once both are in."""

import hashlib
import io
import os
import shutil
import subprocess
import tarfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _bundle(tmp_path):
  """A tar.xz of a tiny package (`fakewarp`), split in two parts, and its .device/warp_bundle."""
  buf = io.BytesIO()
  with tarfile.open(fileobj=buf, mode="w:xz") as tar:
    data = b"VERSION = '1.18.0'\n"
    info = tarfile.TarInfo("fakewarp/__init__.py")
    info.size = len(data)
    tar.addfile(info, io.BytesIO(data))
  blob = buf.getvalue()
  project = tmp_path / "project"
  shutil.copytree(os.path.join(ROOT, "tools", "device"), project / "tools" / "device")
  (project / ".device").mkdir()
  (project / ".device" / "warp_bundle").write_text(
      "parts=2\nmd5=%s\n" % hashlib.md5(blob).hexdigest())
  half = (len(blob) + 1) // 2
  return project, (blob[:half], blob[half:])


def _prelude(project, tmp_path, then="true"):
  env = dict(os.environ, DEVICE_SITE=str(tmp_path / "site"), DEVICE_PARTS=str(tmp_path / "parts"))
  return subprocess.run(["bash", "-c", "source tools/device/prelude.sh && " + then],
                        cwd=project, env=env, capture_output=True, text=True, timeout=60)


def _carry(project, k, part):
  """Leaves only .device-w<k> in the checkout, as a device call that carries that part."""
  for j in (0, 1):
    shutil.rmtree(project / (".device-w%d" % j), ignore_errors=True)
  (project / (".device-w%d" % k)).mkdir()
  (project / (".device-w%d" % k) / ("part%d" % k)).write_bytes(part)


def test_two_calls_install_the_bundle(tmp_path):
  project, parts = _bundle(tmp_path)
  (tmp_path / "site").mkdir()
  (tmp_path / "site" / ".staged").write_text("")  # the wheels of .device/whl: already installed
  _carry(project, 0, parts[0])
  first = _prelude(project, tmp_path)
  assert first.returncode == 0, first.stderr
  assert "1 of 2 parts here" in first.stdout
  assert not (tmp_path / "site" / ".warp").exists()
  _carry(project, 1, parts[1])
  second = _prelude(project, tmp_path, "python3 -c 'import fakewarp; print(fakewarp.VERSION)'")
  assert second.returncode == 0, second.stderr
  assert "warp-lang installed" in second.stdout and "1.18.0" in second.stdout
  assert (tmp_path / "site" / ".warp").exists()


def test_a_corrupt_part_is_refused(tmp_path):
  project, parts = _bundle(tmp_path)
  (tmp_path / "site").mkdir()
  (tmp_path / "site" / ".staged").write_text("")
  _carry(project, 0, parts[0])
  _prelude(project, tmp_path)
  _carry(project, 1, parts[1][:-1] + bytes([parts[1][-1] ^ 1]))
  out = _prelude(project, tmp_path)
  assert "do not match" in out.stderr
  assert not (tmp_path / "site" / ".warp").exists()


def _wheel(path, package, init_source):
  """A minimal pure-Python wheel of `package` whose __init__ is `init_source`."""
  import zipfile
  dist = "%s-1.0.dist-info" % package
  files = {"%s/__init__.py" % package: init_source,
           dist + "/METADATA": "Metadata-Version: 2.1\nName: %s\nVersion: 1.0\n" % package,
           dist + "/WHEEL": "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\n"
                            "Tag: py3-none-any\n"}
  record = "".join("%s,,\n" % name for name in files) + dist + "/RECORD,,\n"
  with zipfile.ZipFile(path, "w") as z:
    for name, text in files.items():
      z.writestr(name, text)
    z.writestr(dist + "/RECORD", record)


def test_wheels_that_do_not_import_together_stop_the_prelude(tmp_path):
  """A staged mujoco that fails at import (as 4.1.0 beside mujoco-core 4.0.1 did) is caught
  when the wheels are installed, not by every command after."""
  project, _ = _bundle(tmp_path)
  (project / ".device" / "warp_bundle").unlink()
  (project / ".device" / "whl").mkdir()
  _wheel(project / ".device" / "whl" / "mujoco-1.0-py3-none-any.whl", "mujoco",
         "raise ImportError(\"Version mismatch between 'mujoco' and 'mujoco-core'\")\n")
  out = _prelude(project, tmp_path, "echo reached")
  assert out.returncode != 0 and "reached" not in out.stdout
  assert "do not import together" in out.stderr
  assert not (tmp_path / "site" / ".staged").exists()


def test_kernels_built_ahead_of_time_are_kept_for_the_suite(tmp_path):
  project, _ = _bundle(tmp_path)
  (tmp_path / "site").mkdir()
  (tmp_path / "site" / ".staged").write_text("")
  with tarfile.open(project / ".device" / "warp_kernels.tar.gz", "w:gz") as tar:
    for name in ("1.18.0/wp_a_1111111/wp_a_1111111.sm90.cubin", "1.18.0/wp_b_2222222/wp_b_2222222.meta"):
      info = tarfile.TarInfo(name)
      info.size = 4
      tar.addfile(info, io.BytesIO(b"data"))
  env = dict(os.environ, DEVICE_SITE=str(tmp_path / "site"), DEVICE_PARTS=str(tmp_path / "parts"),
             DEVICE_KERNELS=str(tmp_path / "kernels"))
  run = lambda: subprocess.run(["bash", "-c", "source tools/device/prelude.sh"], cwd=project,
                               env=env, capture_output=True, text=True, timeout=60)
  first = run()
  assert first.returncode == 0, first.stderr
  assert "warp kernels built ahead of time: 2 modules" in first.stdout
  assert (tmp_path / "kernels/1.18.0/wp_a_1111111/wp_a_1111111.sm90.cubin").read_bytes() == b"data"
  assert "built ahead of time" not in run().stdout   # once per machine


def test_a_device_tree_without_kernels_says_the_gpu_will_build_them(tmp_path):
  """Session 52's new checkout staged no kernels and no call said so: seven jobs compiled Warp's
  modules on the GPU, 145-155 s each."""
  project, _ = _bundle(tmp_path)
  (tmp_path / "site").mkdir()
  (tmp_path / "site" / ".staged").write_text("")
  env = dict(os.environ, DEVICE_SITE=str(tmp_path / "site"), DEVICE_PARTS=str(tmp_path / "parts"),
             DEVICE_KERNELS=str(tmp_path / "kernels"))
  proc = subprocess.run(["bash", "-c", "source tools/device/prelude.sh"], cwd=project, env=env,
                        capture_output=True, text=True, timeout=60)
  assert proc.returncode == 0, proc.stderr
  assert "no warp kernels built ahead of time" in proc.stdout, proc.stdout
