"""kernels_cached: whether numba holds the stage kernels yet, and the notice of robocup-match, -train and -eval."""

import numpy as np
import pytest
from numba.core import config

import robocup_env
from benchmarks.match import main
from estimators import EKFBelief
from estimators.compile_cache import kernels_cached


def test_an_index_file_of_the_stage_kernels_counts_as_cached(tmp_path):
    assert not kernels_cached(str(tmp_path))
    (tmp_path / "deep" / "dir").mkdir(parents=True)
    (tmp_path / "deep" / "dir" / "mean_stages.mean_pool-54.py311.nbi").write_bytes(b"")
    assert not kernels_cached(str(tmp_path))  # another module's index
    (tmp_path / "deep" / "dir" / "stages.localize-40.py311.nbi").write_bytes(b"")
    assert kernels_cached(str(tmp_path))


@pytest.mark.skipif(config.DISABLE_JIT, reason="nothing is compiled or cached with NUMBA_DISABLE_JIT=1")
def test_after_a_step_the_default_cache_holds_them():
    env = EKFBelief(robocup_env.parallel_env(team_size=2))
    env.reset(seed=0)
    env.step({a: np.zeros(4, np.float32) for a in env.agents})
    assert kernels_cached()


def test_robocup_match_says_it_compiles_on_a_cold_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # read by kernels_cached only: numba is configured already
    assert main(["--steps", "3", "--no-progress", "--team-size", "1"]) == 0
    assert "compiling the numba kernels on this first run" in capsys.readouterr().err


@pytest.mark.parametrize("command, main_of", [("robocup-train", "main_train"), ("robocup-eval", "main_eval")])
def test_robocup_train_and_eval_say_it_too(tmp_path, monkeypatch, capsys, command, main_of):
    import agents.train as train
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    args = ["--scenario", "no_such_scenario"] if command == "robocup-train" else []  # each stops at its first check
    assert getattr(train, main_of)(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{command}: compiling the numba kernels on this first run")
    assert f"{command}: error:" in err
    warm = tmp_path / "warm"
    warm.mkdir()
    (warm / "stages.localize-69.py311.nbi").touch()  # an index of the stage kernels: nothing to say
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(warm))
    assert getattr(train, main_of)(args) == 2
    assert "compiling" not in capsys.readouterr().err
