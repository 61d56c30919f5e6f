"""stop_signals: the first Ctrl-C / SIGTERM is a request, the second stops at once."""

import os
import signal
import threading

import pytest

from repmatters import stop_signals


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_first_signal_is_a_request_and_the_second_interrupts(sig):
  before = signal.getsignal(sig)
  heard = []
  with stop_signals.StopRequest("a test", on_request=heard.append) as stop:
    assert stop.requested is None
    os.kill(os.getpid(), sig)
    assert stop.requested == sig.name and heard == [sig.name]
    with pytest.raises(KeyboardInterrupt, match="again: stopping at once"):
      os.kill(os.getpid(), sig)
  assert signal.getsignal(sig) is before


def test_handlers_come_back_after_an_exception():
  before = signal.getsignal(signal.SIGINT)
  with pytest.raises(RuntimeError):
    with stop_signals.StopRequest("a test"):
      raise RuntimeError("boom")
  assert signal.getsignal(signal.SIGINT) is before


def test_outside_the_main_thread_it_installs_nothing():
  before = signal.getsignal(signal.SIGINT)
  seen = []

  def body():
    with stop_signals.StopRequest("a thread") as stop:
      seen.append((stop.requested, signal.getsignal(signal.SIGINT) is before))

  t = threading.Thread(target=body)
  t.start()
  t.join()
  assert seen == [(None, True)]


def test_exit_codes_are_the_shells():
  assert stop_signals.exit_code(None) == 0
  assert stop_signals.exit_code("SIGINT") == 130
  assert stop_signals.exit_code("SIGTERM") == 143
