"""The driver's per-process GPU memory count, parsed from nvidia-smi's CSV."""

from repmatters import device_memory


def test_process_memory_is_summed_over_this_pids_rows():
  text = "4573, 8190\n4481, 6020\n4573, 1024\n"
  assert device_memory.process_mib_from_csv(text, 4573) == 9214.0
  assert device_memory.process_mib_from_csv(text, 4481) == 6020.0


def test_a_process_not_listed_or_not_counted_gives_none():
  assert device_memory.process_mib_from_csv("4573, 8190\n", 99) is None
  assert device_memory.process_mib_from_csv("", 99) is None
  assert device_memory.process_mib_from_csv("No running processes found\n", 99) is None
  assert device_memory.process_mib_from_csv("99, [N/A]\n", 99) is None


def test_on_cpu_the_memory_queries_give_none_or_numbers():
  for value in (device_memory.peak_gib(), device_memory.pool_gib(), device_memory.process_gib()):
    assert value is None or value >= 0
