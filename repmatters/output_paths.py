"""Output files named by flags: their folder is made (or the path refused) before any work."""

import os

from absl import app


def make_folder_for(path: str, flag: str = "--json_out") -> None:
  """Makes the folder of `path` (the flag's file) before any work, so that a bad
  path fails now rather than after the work; app.UsageError naming the flag otherwise."""
  if not path:
    return
  if os.path.isdir(path):
    raise app.UsageError("%s=%s is a directory: give a file path" % (flag, path))
  folder = os.path.dirname(os.path.abspath(path))
  try:
    os.makedirs(folder, exist_ok=True)
  except OSError as e:
    raise app.UsageError("%s=%s: cannot make its folder %s (%s)" % (flag, path, folder, e)) from e
  if not os.access(folder, os.W_OK):
    raise app.UsageError("%s=%s: folder %s is not writable" % (flag, path, folder))
