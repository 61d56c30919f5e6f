"""flag_checks: the first integer flag below 1 is a usage error naming it."""

import types

import pytest
from absl import app

from repmatters import flag_checks


def test_the_first_flag_below_one_is_named():
  ok, zero, negative = (types.SimpleNamespace(name=n, value=v)
                        for n, v in (("num_envs", 4), ("steps", 0), ("repeats", -2)))
  flag_checks.at_least_one(ok)
  with pytest.raises(app.UsageError, match=r"^--steps must be >= 1, got 0$"):
    flag_checks.at_least_one(ok, zero, negative)
