"""quiet_logs: orbax's INFO records dropped from absl's logger, warnings and our INFO kept."""

import logging

from repmatters import quiet_logs


def _record(path, level):
  return logging.LogRecord("absl", level, path, 1, "message", None, None)


def test_drops_only_library_info():
  f = quiet_logs.DropLibraryInfo()
  orbax_file = "/site-packages/orbax/checkpoint/_src/path/atomicity.py"
  assert not f.filter(_record(orbax_file, logging.INFO))
  assert not f.filter(_record(orbax_file, logging.DEBUG))
  assert f.filter(_record(orbax_file, logging.WARNING))
  assert f.filter(_record(orbax_file, logging.ERROR))
  assert f.filter(_record("/work/repmatters/agents/runner.py", logging.INFO))
  assert f.filter(_record("/work/orbax_notes.py", logging.INFO))  # a folder, not a prefix


def test_hide_library_info_on_absl_logger(caplog):
  logger = logging.getLogger("absl")
  before = list(logger.filters)
  try:
    quiet_logs.hide_library_info()
    quiet_logs.hide_library_info()
    added = [f for f in logger.filters if isinstance(f, quiet_logs.DropLibraryInfo)]
    assert len(added) == 1
    with caplog.at_level(logging.INFO):
      logger.handle(_record("/x/orbax/checkpoint/checkpoint_manager.py", logging.INFO))
      logger.handle(_record("/x/orbax/checkpoint/checkpoint_manager.py", logging.WARNING))
      logger.handle(_record("/x/repmatters/agents/runner.py", logging.INFO))
    assert [(r.pathname, r.levelno) for r in caplog.records] == [
        ("/x/orbax/checkpoint/checkpoint_manager.py", logging.WARNING),
        ("/x/repmatters/agents/runner.py", logging.INFO)]
  finally:
    logger.filters[:] = before
