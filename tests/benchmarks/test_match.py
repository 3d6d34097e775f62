import json

import imageio.v3 as iio
import numpy as np
import pytest

from benchmarks.match import main, run_match


def test_match_cli_prints_both_teams_and_writes_a_video_with_overlays(tmp_path, capsys):
    video, plain, out = tmp_path / "m.gif", tmp_path / "plain.gif", tmp_path / "r.json"
    args = ["--steps", "30", "--team-size", "2", "--video-stride", "3", "--seed", "4"]
    assert main(args + ["--video", str(video), "--json", str(out)]) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "blue: team on fused; red: team on ekf" in text and "final score: blue" in text
    assert "blue estimator 'fused': self-pose RMSE" in text and "red estimator 'ekf': self-pose RMSE" in text
    assert "blue radio:" in text and "red radio:" not in text
    assert "100 % 30/30 steps" in captured.err  # the progress bar
    assert main(args + ["--video", str(plain), "--no-overlay", "--no-progress"]) == 0
    frames, bare = iio.imread(video, index=None), iio.imread(plain, index=None)
    assert frames.shape[0] == 10 and frames.shape[-1] in (3, 4)
    assert frames.shape[1:3] == (int(round(2 * 3.7 * 80)) + 36, int(round(2 * 5.2 * 80)))  # carpet + HUD, 80 px/m
    assert frames.shape == bare.shape
    differ = np.any(frames[..., :3] != bare[..., :3], axis=-1)  # the ellipses, trust lines and labels
    assert differ[0].sum() > 200 and differ.mean() < 0.05
    result = json.loads(out.read_text())
    assert result["steps"] == 30 and set(result["score"]) == {"blue", "red"}
    blue = result["teams"]["blue"]
    assert blue["estimator"] == "fused" and blue["comm"]["sent"] == blue["comm"]["used"] <= blue["comm"]["budget"]
    assert result["teams"]["red"]["comm"] is None
    assert blue["possession"] + result["teams"]["red"]["possession"] in (0.0, pytest.approx(1.0))


def test_match_writes_mp4(tmp_path):
    video = tmp_path / "m.mp4"
    r = run_match(steps=12, video=str(video), team_size=1)
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == 12 and r["steps"] == 12


def test_match_is_reproducible():
    a = run_match(blue=("team", "oracle"), red=("random", "oracle"), seed=0, steps=400, team_size=2)
    b = run_match(blue=("team", "oracle"), red=("random", "oracle"), seed=0, steps=400, team_size=2)
    assert a["score"] == b["score"] and a["teams"] == b["teams"]
    assert a["teams"]["blue"]["errors"]["ball_rmse_m"] == 0.0
    c = run_match(seed=1, steps=100, team_size=2)
    d = run_match(seed=1, steps=100, team_size=2)
    assert c["teams"] == d["teams"]
    assert c["teams"]["blue"]["errors"] != c["teams"]["red"]["errors"]  # fused and EKF differ


@pytest.mark.parametrize("kw, message", [
    ({"blue": ("team", "magic")}, "unknown estimator 'magic' for blue"),
    ({"red": ("team", "raw")}, "red: the scripted policy 'team' acts on beliefs; estimator 'raw' is for SB3 models"),
    ({"red": ("nosuch.zip", "ekf")}, "unknown policy 'nosuch.zip': a scripted name"),
    ({"video": "x.avi"}, "must end in .gif or .mp4"),
    ({"steps": 0}, "steps must be >= 1"),
])
def test_match_bad_arguments(kw, message):
    with pytest.raises(ValueError, match=message):
        run_match(**kw)


def test_cli_reports_bad_config(capsys):
    assert main(["--team-size", "9", "--steps", "1"]) == 2
    assert "team_size=9" in capsys.readouterr().err


def test_saved_sb3_models_play_in_a_match_on_beliefs_and_on_raw_observations(tmp_path):
    from stable_baselines3 import PPO

    from agents import SB3Policy, TeamVecEnv, save_model
    from estimators import EKFBelief

    paths = {}
    for name, est in (("belief", EKFBelief), ("raw", None)):
        venv = TeamVecEnv(n_envs=1, estimator=est, team_size=2, max_cycles=20)
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [8]})
        paths[name] = save_model(model, tmp_path / name, venv)
        venv.close()
    r = run_match(blue=(paths["belief"], "fused"), red=(paths["raw"], "raw"), steps=15, team_size=2, seed=2)
    assert r["steps"] == 15 and r["teams"]["blue"]["policy"] == paths["belief"]
    assert r["teams"]["blue"]["errors"]["self_pos_rmse_m"] < 0.5 and r["teams"]["red"]["errors"] is None
    assert r["teams"]["red"]["estimator"] == "raw"
    again = run_match(blue=(paths["belief"], "fused"), red=(paths["raw"], "raw"), steps=15, team_size=2, seed=2)
    assert again["teams"] == r["teams"]
    raw = SB3Policy(paths["raw"])
    assert raw.layout is None and r["observation_frame"] == raw.config.observation_frame != "field"
