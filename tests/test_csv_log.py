"""csv_log.CsvLog: rows append across restarts; new fields widen the header without losing rows."""

import csv

from repmatters.csv_log import CsvLog


def test_new_fields_widen_the_header(tmp_path):
  path = str(tmp_path / "evals.csv")
  log = CsvLog(path)
  log.write({"step": 1, "mig": 0.5})
  log = CsvLog(path)                              # a resumed run, a newer version
  log.write({"step": 2, "mig": 0.25, "mig_independent": 0.125})
  log.write({"step": 3, "mig_independent": 1.0})
  with open(path) as f:
    rows = list(csv.DictReader(f))
  assert list(rows[0]) == ["step", "mig", "mig_independent"]
  assert [(r["step"], r["mig"], r["mig_independent"]) for r in rows] == [
      ("1", "0.5", ""), ("2", "0.25", "0.125"), ("3", "", "1")]
