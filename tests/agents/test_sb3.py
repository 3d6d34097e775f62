"""SB3 adapters: checkers, episode ends, seeding, workers, and short PPO runs per route."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import robocup_env
from agents import Goalie, RandomWalker, SB3Policy, SingleRobotEnv, TeamVecEnv, save_model
from agents.supersuit_route import supersuit_vec_env
from estimators import EKFBelief, OracleBelief

SMALL = {"team_size": 1, "max_cycles": 20}


def params(model) -> torch.Tensor:
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach()


def tiny_ppo(env, seed=0, n_steps=32):
    return PPO("MlpPolicy", env, n_steps=n_steps, batch_size=32, n_epochs=1, seed=seed, device="cpu",
               policy_kwargs={"net_arch": [16]})


@pytest.mark.parametrize("estimator", [None, OracleBelief, EKFBelief])
def test_single_robot_env_passes_gymnasium_and_sb3_checkers(estimator):
    env = SingleRobotEnv(others=RandomWalker, estimator=estimator, **SMALL)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    env.close()


def test_team_vec_env_reports_truncation_with_terminal_observation():
    venv = TeamVecEnv(n_envs=2, team_size=2, max_cycles=5, opponent=RandomWalker, estimator=OracleBelief)
    assert venv.num_envs == 4  # 2 copies x 2 blue robots
    venv.seed(7)
    first = venv.reset()
    for _ in range(4):
        _, _, dones, infos = venv.step(np.zeros((4, 4)))
        assert not dones.any() and "terminal_observation" not in infos[0]
    obs, rewards, dones, infos = venv.step(np.zeros((4, 4)))
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == venv.observation_space.shape
        assert info["episode"]["l"] == 5 and info["episode"]["goals_for"] == 0
    assert not np.array_equal(infos[0]["terminal_observation"], obs[0])  # the returned obs is the next episode's
    # the automatic reset continues copy 0's seeded stream: a fresh env seeded alike draws the same start
    venv2 = TeamVecEnv(n_envs=2, team_size=2, max_cycles=5, opponent=RandomWalker, estimator=OracleBelief)
    venv2.seed(7)
    np.testing.assert_array_equal(venv2.reset(), first)
    venv.close()
    venv2.close()


def roll_into_red_goal(learner: str):
    """A 1 v 1 with the ball rolling into red's goal (red's keeper moved away): the last
    step's rewards, dones and infos."""
    venv = TeamVecEnv(n_envs=1, learner=learner, team_size=1, max_cycles=50, end_on_goal=True,
                      estimator=OracleBelief, opponent=None)
    venv.seed(0)
    venv.set_options({"ball": (4.2, 0.0, 1.5, 0.0), "poses": {"red_0": (-3.0, 2.0, 0.0)}})
    venv.reset()
    for _ in range(50):
        _, rewards, dones, infos = venv.step(np.zeros((1, 4)))
        if dones[0]:
            break
    venv.close()
    return rewards, dones, infos


def test_team_vec_env_goal_is_a_terminal_state_with_the_learner_teams_return():
    rewards, dones, infos = roll_into_red_goal("blue")
    assert dones[0] and infos[0]["goal"] == "blue"
    assert infos[0]["TimeLimit.truncated"] is False
    assert infos[0]["episode"]["goals_for"] == 1 and infos[0]["episode"]["goals_against"] == 0
    assert rewards[0] == pytest.approx(1.0) and infos[0]["episode"]["r"] == pytest.approx(1.0)


def test_red_learner_gets_red_rewards():
    rewards, dones, infos = roll_into_red_goal("red")
    assert dones[0] and infos[0]["goal"] == "blue" and rewards[0] == pytest.approx(-1.0)
    assert infos[0]["episode"]["goals_against"] == 1 and infos[0]["episode"]["goals_for"] == 0


def test_workers_give_the_serial_results_across_automatic_resets():
    def run(workers):
        venv = TeamVecEnv(n_envs=3, workers=workers, team_size=1, max_cycles=15, opponent=Goalie,
                          estimator=OracleBelief, start_method="fork")
        venv.seed(11)
        rng = np.random.default_rng(0)
        out, held, ends = [venv.reset()], [], []
        for _ in range(40):
            obs, rew, done, infos = venv.step(rng.uniform(-1, 1, (3, 4)))
            held.append((obs, obs.copy()))  # a returned array is the caller's: later steps leave it alone
            out += [obs, rew[:, None], done[:, None]]
            for i, info in enumerate(infos):
                assert set(info) >= {"goal", "kicked", "last_touch"}
                if "terminal_observation" in info:
                    episode = {key: v for key, v in info["episode"].items() if key != "t"}
                    ends.append((i, info["terminal_observation"].tobytes(), info["TimeLimit.truncated"], episode))
                else:
                    ends.append((i, info["goal"], info["kicked"], info["last_touch"]))
        venv.close()
        for obs, copy in held:
            np.testing.assert_array_equal(obs, copy)
        return np.concatenate([o.reshape(3, -1) for o in out], axis=1), ends

    serial, serial_ends = run(1)
    assert sum(len(e) == 4 and isinstance(e[1], bytes) for e in serial_ends) == 6  # two resets of each copy
    for workers in (2, 3):  # this process and one worker; this process and two
        steps, ends = run(workers)
        np.testing.assert_array_equal(steps, serial)
        assert ends == serial_ends


def test_ppo_same_seed_gives_identical_parameters_across_automatic_resets():
    def train(seed):
        venv = TeamVecEnv(n_envs=2, opponent=Goalie, estimator=OracleBelief, **SMALL)
        model = tiny_ppo(venv, seed)
        model.learn(96)  # 48 steps per copy: two automatic resets
        venv.close()
        return params(model)

    a, b, c = train(0), train(0), train(1)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_ppo_through_team_vec_env_saves_loads_and_plays(tmp_path):
    venv = TeamVecEnv(n_envs=2, opponent=Goalie, estimator=OracleBelief, **SMALL)
    model = tiny_ppo(venv)
    model.learn(64)
    path = save_model(model, tmp_path / "team", venv)
    policy = SB3Policy(path)
    assert policy.spec["estimator"] == "estimators.wrappers.OracleBelief"
    env = OracleBelief(robocup_env.parallel_env(config=policy.config))
    env.reset(seed=3)
    for agent in ("blue_0", "red_0"):
        action = policy.act(env.belief(agent))
        assert action.shape == (4,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1)
    expected, _ = model.predict(policy.layout.encode(env.belief("blue_0")), deterministic=True)
    np.testing.assert_allclose(policy.act(env.belief("blue_0")), np.clip(expected, -1, 1))
    # a belief model plays other team sizes: it encodes the slots it was trained with
    big = EKFBelief(robocup_env.parallel_env(team_size=4))
    big.reset(seed=0)
    in_4v4 = SB3Policy.load(path, config=big.config).act(big.belief("red_3"))
    assert in_4v4.shape == (4,) and np.all(np.abs(in_4v4) <= 1)
    # the loaded model is usable as a self-play opponent, also in worker processes
    selfplay = TeamVecEnv(n_envs=2, workers=2, opponent=policy, estimator=OracleBelief, start_method="fork", **SMALL)
    selfplay.seed(0)
    selfplay.reset()
    _, _, _, infos = selfplay.step(np.zeros((2, 4)))
    assert len(infos) == 2
    selfplay.close()
    venv.close()


def test_a_model_trained_through_vec_normalize_acts_on_its_saved_statistics(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize
    venv = VecNormalize(TeamVecEnv(n_envs=2, opponent=Goalie, estimator=OracleBelief, **SMALL), gamma=0.99)
    model = tiny_ppo(venv)
    model.learn(64)
    path = save_model(model, tmp_path / "norm", venv)
    policy = SB3Policy(path)
    norm = policy.spec["obs_norm"]
    np.testing.assert_array_equal(norm["mean"], venv.obs_rms.mean)
    assert norm["clip"] == 10.0 and norm["count"] == venv.obs_rms.count > 64
    assert np.ptp(norm["mean"]) > 0  # the statistics moved from their start (mean 0)
    env = OracleBelief(robocup_env.parallel_env(config=policy.config))
    env.reset(seed=3)
    vector = policy.layout.encode(env.belief("blue_0"))
    expected, _ = model.predict(venv.normalize_obs(vector[None]), deterministic=True)
    np.testing.assert_allclose(policy.act(env.belief("blue_0")), np.clip(expected[0], -1, 1), rtol=1e-6)
    unnormalized, _ = model.predict(vector[None], deterministic=True)
    assert not np.allclose(unnormalized, expected)  # the normalization matters to the action
    # a feature that never varied in training counts as variance 1: moved off its mean it is
    # not blown up to the clip (a keeper's slot for a model trained without opponents)
    k = int(np.argmax(np.abs(vector - np.asarray(norm["mean"]))))
    assert abs(vector[k] - norm["mean"][k]) > 1e-3
    unseen = {**policy.spec, "obs_norm": {**norm, "var": [0.0 if i == k else v for i, v in enumerate(norm["var"])]}}
    floored = np.asarray(unseen["obs_norm"]["var"])
    floored[k] = 1.0
    z = np.clip((vector - np.asarray(norm["mean"])) / np.sqrt(floored + norm["epsilon"]), -10, 10)
    assert abs(z[k]) < 10
    expected, _ = model.predict(z[None].astype(np.float32), deterministic=True)
    np.testing.assert_allclose(SB3Policy(model, spec=unseen).act(env.belief("blue_0")), np.clip(expected[0], -1, 1),
                               rtol=1e-6)
    bad = {**policy.spec, "obs_norm": {**norm, "mean": norm["mean"][:-1]}}
    with pytest.raises(ValueError, match="obs_norm has shape"):
        SB3Policy(model, spec=bad)
    venv.close()


def test_ppo_through_single_robot_env_saves_loads_and_acts(tmp_path):
    env = SingleRobotEnv(others=Goalie, estimator=OracleBelief, **SMALL)
    model = tiny_ppo(env)
    model.learn(64)
    path = save_model(model, tmp_path / "single.zip", env)
    policy = SB3Policy(path)
    obs, _ = env.reset(seed=0)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.act(env.env.belief("blue_0")), np.clip(expected, -1, 1), rtol=1e-6)
    env.close()


def test_ppo_through_supersuit_seeds_and_reports_truncation(tmp_path):
    def train(seed):
        venv = supersuit_vec_env(robocup_env.parallel_env(**SMALL), n_envs=2)
        model = tiny_ppo(venv, seed)
        model.learn(64)  # 32 steps per slot: one automatic reset (max_cycles 20)
        return model, venv

    (a, venv), (b, _) = train(0), train(0)
    assert torch.equal(params(a), params(b))
    venv.seed(0)
    venv.reset()
    for _ in range(19):
        venv.step(np.zeros((4, 4)))
    _, _, dones, infos = venv.step(np.zeros((4, 4)))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    a.save(tmp_path / "ss.zip")
    loaded = PPO.load(tmp_path / "ss.zip", device="cpu")
    act, _ = loaded.predict(venv.reset(), deterministic=True)
    assert act.shape == (4, 4)
    venv.close()


def test_raw_model_cannot_act_on_beliefs_but_plays_observations(tmp_path):
    venv = TeamVecEnv(n_envs=1, **SMALL)
    model = tiny_ppo(venv)
    policy = SB3Policy(model, spec=venv.model_spec())
    beliefs = OracleBelief(robocup_env.parallel_env(**SMALL))
    beliefs.reset(seed=0)
    with pytest.raises(TypeError, match="trained on raw observations"):
        policy.act(beliefs.belief("blue_0"))
    obs = venv.reset()
    assert policy.act_batch(obs).shape == (1, 4)
    np.testing.assert_array_equal(policy.act(obs[0]), policy.act_batch(obs)[0])
    path = save_model(model, tmp_path / "raw", venv)
    assert SB3Policy.load(path, config=policy.config).layout is None
    with pytest.raises(ValueError, match=r"trained on raw observations of a \(1, 1\) match; it cannot play team sizes \(4, 4\)"):
        SB3Policy.load(path, config=robocup_env.make_config(team_size=4))
    with pytest.raises(ValueError, match="needs the model spec"):
        SB3Policy(model)
    model.save(tmp_path / "plain.zip")
    with pytest.raises(ValueError, match="has no robocup.json"):
        SB3Policy(tmp_path / "plain.zip")
    venv.close()


def test_bad_arguments_raise_with_the_value():
    with pytest.raises(ValueError, match=r"workers must be an integer in 1..n_envs=2, got 3"):
        TeamVecEnv(n_envs=2, workers=3)
    with pytest.raises(ValueError, match="n_envs must be an integer >= 1, got 0"):
        TeamVecEnv(n_envs=0)
    with pytest.raises(ValueError, match="learner must be 'blue' or 'red', got 'green'"):
        TeamVecEnv(learner="green")
    with pytest.raises(TypeError, match="opponent built int for 'red_0', which is not a Policy"):
        TeamVecEnv(opponent=lambda agent: 3, **SMALL)
    with pytest.raises(TypeError, match="not a belief wrapper"):
        TeamVecEnv(estimator=lambda env: env, **SMALL)
    with pytest.raises(ValueError, match="unknown agent 'blue_5'"):
        SingleRobotEnv(agent="blue_5", **SMALL)
