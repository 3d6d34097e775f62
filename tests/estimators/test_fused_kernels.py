"""The fused wrapper's own kernels (radio, trust, assessment): bit for bit against their
numpy / Python forms (``tests/oracles.py``)."""

import numpy as np
import oracles

from estimators import kernels


def test_send_due_equals_the_numpy_form():
    """``send_due`` (the send rule's priorities: ball events, pose events, heartbeats, the
    minimum interval) against the numpy code of ``SendPolicy.due`` it replaced, on random
    states with every priority present; NaN last times are set in place as numpy set them."""
    gen = np.random.default_rng(11)
    seen = set()
    for trial in range(200):
        N = 8
        last = np.where(gen.uniform(size=N) < 0.2, np.nan, gen.uniform(0, 12, N))
        told_pose, told_ok, told_ball = gen.uniform(-1, 1, (N, 2)), gen.uniform(size=N) < 0.7, gen.uniform(-1, 1, (N, 4))
        pose, ball_ok, ball = told_pose + gen.normal(0, 0.5, (N, 2)), gen.uniform(size=N) < 0.7, gen.uniform(-1, 1, (N, 4))
        pose = np.concatenate([pose, gen.uniform(-3, 3, (N, 1))], axis=1)
        A = gen.normal(0, 0.2, (N, 4, 4))
        ball_P = A @ A.swapaxes(1, 2)
        remaining = gen.integers(-2, 400, N)
        now = float(gen.uniform(5, 30))
        args = (told_pose, told_ok, told_ball, pose, ball_ok, ball, ball_P, remaining, 4, 600.0, 1.0, 10.0, 0.6, 0.3)
        want, want_last = oracles.send_due(now, last, *args)
        got_last = last.copy()
        got = kernels.send_due(now, got_last, *args)
        assert got.tolist() == want.tolist() and np.array_equal(got_last, want_last), trial
        seen.update(got.tolist())
    assert seen == {0, 1, 2, 3}
