"""Signals for binary tests: stop a running binary once a log file of it has rows."""

import signal
import subprocess
import time
from typing import Tuple


def signal_after_rows(proc: subprocess.Popen, path, rows: int = 2, sig=signal.SIGTERM,
                      timeout_s: float = 240) -> Tuple[str, str]:
  """Waits until the text file `path` has `rows` lines (header included), sends `sig` to
  `proc` and returns its (stdout, stderr); the process is killed if it outlives that."""
  try:
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None and not (
        path.exists() and len(path.read_text().splitlines()) >= rows):
      time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read()[-2000:]
    proc.send_signal(sig)
    return proc.communicate(timeout=timeout_s)
  finally:
    proc.kill()
