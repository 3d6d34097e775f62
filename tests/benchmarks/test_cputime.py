"""CPU time per step of the raw, EKF and fused envs (``python -m benchmarks.cputime``)."""

import json

import numpy as np
import pytest

from benchmarks.cputime import cpu_us_per_step, main


def test_cputime_command_prints_what_each_wrapper_adds(tmp_path, capsys):
    out = tmp_path / "cpu.json"
    # two repeats: the best one is past the first steps' loading of the kernels from the cache
    assert main(["--steps", "30", "--repeats", "2", "--label", "abc123", "--json", str(out)]) == 0
    row = json.loads(out.read_text())
    assert row["label"] == "abc123" and all(np.isfinite(row[k]) for k in ("raw_us", "ekf_adds_us", "fused_adds_us"))
    assert row["fused_own_us"] == pytest.approx(row["fused_adds_us"] - row["ekf_adds_us"])
    text = capsys.readouterr().out
    assert text.startswith("abc123: raw ") and "EKF adds" in text and "x EKF's), fused own" in text


def test_cputime_refuses_an_empty_run(capsys):
    with pytest.raises(SystemExit):
        main(["--steps", "0"])
    assert "--steps and --repeats must be >= 1 (got 0, 3)" in capsys.readouterr().err
    assert np.isfinite(cpu_us_per_step(None, steps=5, repeats=2))
