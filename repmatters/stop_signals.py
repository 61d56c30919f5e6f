"""Ctrl-C and SIGTERM as a request to stop cleanly: finish the step under way, save, exit.

Inside `with StopRequest("what is running") as stop:` the first SIGINT or SIGTERM only sets
`stop.requested` (the signal's name) and logs what will happen; the loop checks it, saves and
leaves. A second one raises KeyboardInterrupt at once, for a user who cannot wait. The previous
handlers come back on exit. Outside the main thread (where Python cannot install handlers) it
does nothing, and `requested` stays None.

Python runs the handler only between bytecodes, so a signal that arrives during a long jitted
call is seen when the call returns.
"""

import logging
import signal
import threading
from typing import Callable, Dict, Optional

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def exit_code(signal_name: Optional[str]) -> int:
  """The shell's code for a run a signal stopped (128 + its number; 0 when none did)."""
  return 128 + int(getattr(signal, signal_name)) if signal_name else 0


class StopRequest:
  """A context manager; `requested` is 'SIGINT' / 'SIGTERM' once one arrived, else None."""

  def __init__(self, what: str, on_request: Optional[Callable[[str], None]] = None):
    self.what = what
    self.requested: Optional[str] = None
    self._on_request = on_request
    self._previous: Dict[int, object] = {}

  def _handle(self, signum, frame):
    del frame
    name = signal.Signals(signum).name
    if self.requested is not None:
      raise KeyboardInterrupt("%s again: stopping at once, without saving" % name)
    self.requested = name
    logging.warning("%s: %s received, stopping after the step under way and saving "
                    "(send it again to stop at once, without saving)", self.what, name)
    if self._on_request is not None:
      self._on_request(name)

  def __enter__(self) -> "StopRequest":
    if threading.current_thread() is threading.main_thread():
      for s in SIGNALS:
        self._previous[s] = signal.signal(s, self._handle)
    return self

  def __exit__(self, *exc) -> None:
    for s, handler in self._previous.items():
      signal.signal(s, handler)
    self._previous.clear()

