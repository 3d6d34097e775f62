import json

import imageio.v3 as iio
import pytest

from benchmarks.match import main, run_match


def test_match_cli_prints_score_and_writes_gif(tmp_path, capsys):
    video = tmp_path / "m.gif"
    out = tmp_path / "r.json"
    assert main(["--steps", "40", "--team-size", "2", "--video", str(video), "--video-stride", "4",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "final score: blue" in text and "estimator 'ekf': self-pose RMSE" in text
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == 10 and frames.shape[-1] in (3, 4)
    result = json.loads(out.read_text())
    assert result["steps"] == 40 and set(result["score"]) == {"blue", "red"}


def test_match_writes_mp4(tmp_path):
    video = tmp_path / "m.mp4"
    r = run_match(steps=12, video=str(video), team_size=1)
    assert video.stat().st_size > 1000 and r["steps"] == 12


def test_match_is_reproducible_and_scores_goals():
    a = run_match(seed=0, steps=3000, estimator="oracle")
    b = run_match(seed=0, steps=3000, estimator="oracle")
    assert a["score"] == b["score"]
    assert a["score"]["blue"] + a["score"]["red"] >= 1
    c = run_match(seed=1, steps=300)
    d = run_match(seed=1, steps=300)
    assert c["errors"] == d["errors"] and c["score"] == d["score"]


@pytest.mark.parametrize("kw, message", [
    ({"estimator": "magic"}, "unknown estimator 'magic'"),
    ({"video": "x.avi"}, "must end in .gif or .mp4"),
    ({"steps": 0}, "steps must be >= 1"),
])
def test_match_bad_arguments(kw, message):
    with pytest.raises(ValueError, match=message):
        run_match(**kw)


def test_cli_reports_bad_config(capsys):
    assert main(["--team-size", "9", "--steps", "1"]) == 2
    assert "team_size=9" in capsys.readouterr().err
