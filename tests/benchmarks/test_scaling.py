"""Cost per step against team size (``python -m benchmarks.scaling``) and memory per env."""

import json

import pytest

from benchmarks.scaling import exponent, main
from benchmarks.throughput import memory_per_env


def test_exponent_of_power_laws():
    assert exponent([2, 4, 8], [3.0, 6.0, 12.0]) == pytest.approx(1.0)
    assert exponent([2, 4, 8], [1.0, 4.0, 16.0]) == pytest.approx(2.0)
    assert exponent([2, 4, 8], [5.0, 5.0, 5.0]) == pytest.approx(0.0, abs=1e-12)


def test_scaling_command_prints_the_table_and_writes_the_plot(tmp_path, capsys):
    png, out = tmp_path / "scaling.png", tmp_path / "scaling.json"
    assert main(["--sizes", "1,2", "--steps", "30", "--repeats", "1", "--plot", str(png), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    rows = json.loads(out.read_text())
    assert [(r["n"], r["robots"]) for r in rows] == [(1, 2), (2, 4)]
    assert all(r[k] > 0 for r in rows for k in ("raw", "EKF", "fused"))
    assert text.count("cost ~ robots^") == 3 and "2v2 costs" in text and "aim no worse than linear" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SystemExit):
        main(["--sizes", "3"])
    assert "--sizes '3': at least two team sizes in 1..7" in capsys.readouterr().err


def test_each_further_env_adds_less_than_5_mb():
    probe = memory_per_env(3, steps=20)
    assert probe["peak_one_mb"] > probe["imports_mb"] > 50
    assert 0.0 <= probe["per_env_mb"] < 5.0
