"""Property-based checks over random configurations (Hypothesis)."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robocup_env

configs = st.fixed_dictionaries({
    "team_size": st.integers(1, 7),
    "field": st.sampled_from(["spl", "spl2012"]),
    "sensor_mode": st.sampled_from(["camera", "global_eye"]),
    "camera.robot_identity": st.sampled_from(["team", "full", "none"]),
    "camera.landmark_identity": st.sampled_from(["id", "type"]),
    "camera.head_mode": st.sampled_from(["fixed", "scan"]),
    "camera.ghost_ball_rate": st.floats(0.0, 1.0),
    "camera.fov": st.floats(0.2, 6.28),
})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs, seed=st.integers(0, 2 ** 31 - 1))
def test_observations_stay_in_space_and_decode_to_the_info_frame(cfg, seed):
    env = robocup_env.parallel_env(max_cycles=15, **cfg)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while True:
        for a in env.possible_agents:
            space = env.observation_space(a)
            assert space.contains(obs[a]), (a, obs[a][~((obs[a] >= space.low) & (obs[a] <= space.high))])
            dec = env.layout.decode(obs[a], a)
            info = infos[a]["camera"]
            assert [d.kind for d in dec.detections] == [d.kind for d in info.detections]
            assert [d.agent for d in dec.detections] == [d.agent for d in info.detections]
        if not env.agents:
            break
        obs, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 5), m=st.integers(1, 12), seed=st.integers(0, 10 ** 6))
def test_grouped_update_matches_stacked_update(n, m, seed):
    from estimators.bank import bank_update, bank_update_grouped
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    A = rng.normal(size=(n, 3, 3))
    P = A @ np.swapaxes(A, 1, 2) + 0.05 * np.eye(3)
    owner = rng.integers(0, n, m)
    H = rng.normal(size=(m, 2, 3))
    y = rng.normal(size=(m, 2))
    r = rng.uniform(0.05, 2.0, (m, 2))
    x1, P1, _ = bank_update_grouped(x, P, owner, y, H, r)
    for i in range(n):
        k = owner == i
        if not k.any():
            assert np.array_equal(P1[i], P[i])
            continue
        x2, P2, _ = bank_update(x[i:i + 1], P[i:i + 1], y[k].reshape(1, -1), H[k].reshape(1, -1, 3),
                                np.diag(r[k].ravel())[None])
        np.testing.assert_allclose(x1[i], x2[0], atol=1e-8)
        np.testing.assert_allclose(P1[i], P2[0], atol=1e-8)
        assert (np.linalg.eigvalsh(P1[i]) > 0).all()
