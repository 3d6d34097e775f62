"""One process against two at once (``python -m benchmarks.cores``)."""

import json

import pytest

from benchmarks.cores import main


def test_cores_command_prints_each_workloads_ratio(tmp_path, capsys):
    out = tmp_path / "cores.json"
    assert main(["--steps", "20", "--estimators", "raw", "--json", str(out)]) == 0
    row, = json.loads(out.read_text())
    assert row["workload"] == "raw" and row["one"] > 0 and len(row["two"]) == 2
    assert row["ratio"] == pytest.approx(sum(row["two"]) / row["one"])
    assert "2 / 1" in capsys.readouterr().out
    with pytest.raises(RuntimeError, match="a probe of 'nope' failed"):
        main(["--steps", "5", "--estimators", "nope"])
