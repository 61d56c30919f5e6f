"""Flag checks that binaries run before any work: app.UsageError naming the flag."""

from absl import app


def at_least_one(*holders) -> None:
  """app.UsageError for the first integer flag (a FlagHolder) whose value is below 1."""
  for holder in holders:
    if holder.value < 1:
      raise app.UsageError("--%s must be >= 1, got %d" % (holder.name, holder.value))
