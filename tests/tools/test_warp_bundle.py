"""tools/device/warp_bundle.sh: parts sized to the device tool's carry limit beside the tree."""

import hashlib
import io
import os
import shutil
import subprocess
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _project(tmp_path, tree_bytes):
  """A git checkout with a tracked file of `tree_bytes`, tools/device/ and a staged fake wheel
  of warp (2.5 MB of random bytes: the bundle xz cannot shrink) in $TMPDIR."""
  project = tmp_path / "project"
  shutil.copytree(os.path.join(ROOT, "tools", "device"), project / "tools" / "device")
  (project / ".gitignore").write_text("/.device/\n/.device-w*/\n")
  (project / "notes.bin").write_bytes(os.urandom(tree_bytes))
  subprocess.run("git init -q && git add -A && git -c user.email=t@t -c user.name=t commit -qm t",
                 shell=True, cwd=project, check=True)
  buf = io.BytesIO()
  with zipfile.ZipFile(buf, "w") as whl:
    whl.writestr("warp/__init__.py", "VERSION = 'fake'\n")
    whl.writestr("warp/bin/warp.so", os.urandom(2_500_000))
    whl.writestr("warp/bin/warp-clang.so", os.urandom(1000))   # left out of the bundle
    whl.writestr("warp_lang-0.0.dist-info/METADATA", "Name: warp-lang\n")
  (tmp_path / "warp_lang-0.0-py3-none-any.whl").write_bytes(buf.getvalue())
  device = project / ".device"
  device.mkdir()
  (device / "warp_wheel_name").write_text("warp_lang-0.0-py3-none-any.whl\n")
  (device / "warp_wheel_md5").write_text(hashlib.md5(buf.getvalue()).hexdigest() + "\n")
  (device / "whl.bin").write_bytes(b"\0" * 100_000)   # stands in for .device/whl's wheels
  return project


def _bundle(project, tmp_path, **env):
  return subprocess.run(["bash", "tools/device/warp_bundle.sh"], cwd=project, capture_output=True,
                        text=True, timeout=120, env=dict(os.environ, TMPDIR=str(tmp_path), **env))


def _size(path):
  return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)


def test_parts_fill_each_call_to_the_carry_limit(tmp_path):
  tree = 300_000
  project = _project(tmp_path, tree)
  limit = tree + 1_300_000
  out = _bundle(project, tmp_path, CARRY_LIMIT_BYTES=str(limit), CARRY_MARGIN_BYTES="100000")
  assert out.returncode == 0, out.stderr
  parts = sorted(p for p in os.listdir(project) if p.startswith(".device-w"))
  assert parts == [".device-w0", ".device-w1", ".device-w2"]
  # The tree here is notes.bin, tools/ and .gitignore: each call's carry stays under the limit.
  tree_now = _size(project) - _size(project / ".device") - sum(
      _size(project / p) for p in parts) - _size(project / ".git")
  assert _size(project / ".device") + _size(project / ".device-w0") + tree_now <= limit - 100_000
  for p in parts[1:]:
    assert _size(project / p) + tree_now <= limit - 100_000
  blob = b"".join((project / (".device-w%d" % k) / ("part%d" % k)).read_bytes() for k in range(3))
  meta = (project / ".device" / "warp_bundle").read_text()
  assert meta == "parts=3\nmd5=%s\n" % hashlib.md5(blob).hexdigest()
  assert out.stdout.splitlines()[-3:] == [
      'call 1: carry [".device", ".device-w0"]', 'call 2: carry [".device-w1"]',
      'call 3: carry [".device-w2"] beside the visit\'s main command']
  # What travels unpacks to the wheel's tree less warp-clang.so
  listing = subprocess.run(["tar", "tJf", "-"], input=blob, capture_output=True, check=True)
  names = listing.stdout.decode().split()
  assert "warp/bin/warp.so" in names and "warp/bin/warp-clang.so" not in names


def test_a_tree_too_big_for_the_limit_is_refused(tmp_path):
  project = _project(tmp_path, 300_000)
  out = _bundle(project, tmp_path, CARRY_LIMIT_BYTES="900000")
  assert out.returncode == 1
  assert "leaves no room" in out.stderr


def test_a_tree_that_leaves_no_room_for_device_is_refused(tmp_path):
  """.device/ travels whole in the first call: the tree beside it must fit the limit too."""
  project = _project(tmp_path, 300_000)
  limit = 300_000 + 50_000 + 1_200_000   # the tree (notes.bin, tools/) and about 1.2 MB of room
  (project / ".device" / "whl.bin").write_bytes(b"\0" * 1_400_000)   # .device/ over that room
  out = _bundle(project, tmp_path, CARRY_LIMIT_BYTES=str(limit), CARRY_MARGIN_BYTES="0")
  assert out.returncode == 1, out.stdout
  assert "come to more than the carry limit" in out.stderr
  # Where .device/ fits beside the tree but leaves no room for part 0, it travels alone.
  (project / ".device" / "whl.bin").write_bytes(b"\0" * 1_000_000)
  out = _bundle(project, tmp_path, CARRY_LIMIT_BYTES=str(limit), CARRY_MARGIN_BYTES="0")
  assert out.returncode == 0, out.stderr
  assert '(.device/ alone fills a call)' in out.stdout
  assert 'call 1: carry [".device"]' in out.stdout.splitlines()
