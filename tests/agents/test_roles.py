import math

import numpy as np
import pytest

import agents
import robocup_env
from agents import BallChaser, Goalie, RandomWalker, Striker, TeamPolicy
from estimators import OracleBelief
from estimators.belief import Belief, Estimate
from robocup_env.config import RoboCupConfig

CFG = RoboCupConfig(field="spl2012", team_size=2)
HL = CFG.field.half_length


def belief(agent, pose, ball=None, mates=None):
    return Belief(agent, 0.0, Estimate(np.array(pose, float), np.zeros((3, 3))),
                  None if ball is None else Estimate(np.array([*ball, 0, 0], float), np.zeros((4, 4))),
                  {a: Estimate(np.array(p, float), np.zeros((2, 2))) for a, p in (mates or {}).items()}, [])


@pytest.mark.parametrize("cls", [BallChaser, Striker, Goalie, TeamPolicy])
@pytest.mark.parametrize("agent", ["blue_0", "blue_1", "red_1"])
def test_actions_are_float32_4_in_bounds_with_and_without_ball(cls, agent):
    p = cls(CFG)
    assert isinstance(p, agents.Policy)
    p.reset(0)
    for ball in [None, (0.5, 0.3), (-2.9, 1.9), (0.0, 0.0)]:
        for pose in [(0, 0, 0), (2.0, -1.5, 3.0), (-2.8, 0.1, -1.0)]:
            a = p.act(belief(agent, pose, ball, {"blue_0": (-2.7, 0.0)}))
            assert a.dtype == np.float32 and a.shape == (4,)
            assert np.all(np.abs(a) <= 1.0)


def test_default_config_and_bad_config():
    assert BallChaser().config == RoboCupConfig()
    with pytest.raises(TypeError, match="BallChaser needs a RoboCupConfig, got dict"):
        BallChaser({"team_size": 2})
    with pytest.raises(ValueError, match="Striker: behind=-1"):
        Striker(CFG, behind=-1)
    with pytest.raises(ValueError, match="Goalie: radius=0"):
        Goalie(CFG, radius=0)


def test_ball_chaser_turns_to_a_ball_on_its_left_and_kicks_at_the_feet():
    p = BallChaser(CFG)
    a = p.act(belief("blue_1", (0, 0, 0), (0.5, 1.0)))
    assert a[2] > 0.5 and a[3] < 0 and a[1] > 0
    a = p.act(belief("blue_1", (0, 0, 0), (0.5, -1.0)))
    assert a[2] < -0.5
    # ball 0.3 m ahead: gap 0.05 m < kick_reach 0.12, on the heading
    assert p.act(belief("blue_1", (0, 0, 0), (0.3, 0.0)))[3] == 1.0
    assert p.act(belief("blue_1", (0, 0, 0), (0.5, 0.0)))[3] == -1.0  # gap 0.25 m: out of reach
    searching = p.act(belief("blue_1", (1, 1, 2), None))
    np.testing.assert_allclose(searching, [0, 0, 0.5, -1], atol=1e-6)


@pytest.mark.parametrize("agent, goal_x", [("blue_1", HL), ("red_1", -HL)])
def test_striker_approach_point_is_behind_the_ball(agent, goal_x):
    s = Striker(CFG)
    for ball in [(0.0, 0.0), (1.5, 1.0), (-2.0, -1.5)]:
        b = belief(agent, (0, 1.5, 0), ball)
        p = s.approach_point(b)
        goal, ball = np.array([goal_x, 0.0]), np.array(ball)
        standoff = CFG.robot.radius + CFG.ball.radius + s.behind
        assert np.hypot(*(p - ball)) == pytest.approx(standoff)
        # on the line goal -> ball, beyond the ball: farther from the goal by the standoff
        assert np.hypot(*(p - goal)) == pytest.approx(np.hypot(*(ball - goal)) + standoff)
        cross = (ball - goal)[0] * (p - goal)[1] - (ball - goal)[1] * (p - goal)[0]
        assert cross == pytest.approx(0.0, abs=1e-9)


def test_striker_goes_around_a_ball_between_itself_and_its_own_goal():
    s = Striker(CFG)
    # blue robot at x = 1 faces -x toward its own goal with the ball between: no kick, sidesteps
    a = s.act(belief("blue_1", (1.0, 0.0, math.pi), (0.7, 0.0)))
    assert a[3] == -1.0
    # lined up behind the ball facing the goal, ball at the feet: kicks
    a = s.act(belief("blue_1", (0.0, 0.0, 0.0), (0.3, 0.0)))
    assert a[3] == 1.0 and a[0] > 0


@pytest.mark.parametrize("agent", ["blue_0", "red_0"])
def test_goalie_stands_between_ball_and_goal_in_its_penalty_area(agent):
    g = Goalie(CFG)
    s = 1.0 if agent.startswith("blue") else -1.0
    goal = np.array([-s * HL, 0.0])
    fc = CFG.field
    for ball in [(0.0, 0.0), (-1.0 * s, 1.8), (-2.0 * s, -1.9), (1.5 * s, 0.5)]:
        t = g.target(belief(agent, (-s * 2.5, 0, 0), ball))
        depth = s * (t[0] - goal[0])
        assert 0 < depth <= fc.penalty_area_depth and abs(t[1]) <= fc.penalty_area_width / 2
        d = np.array(ball) - goal
        cross = d[0] * (t - goal)[1] - d[1] * (t - goal)[0]
        assert cross == pytest.approx(0.0, abs=1e-9) and (t - goal) @ d > 0  # on the segment, toward the ball
        assert np.hypot(*(t - goal)) == pytest.approx(g.radius)
    home = g.target(belief(agent, (0, 0, 0), None))
    assert home[1] == 0 and abs(home[0] - goal[0]) < 0.3
    a = g.act(belief(agent, (home[0], 0, 0), None))
    assert a[2] == pytest.approx(0.5) and a[3] == -1.0  # no ball: searches at the goal


def test_goalie_clears_but_never_toward_its_own_goal():
    g = Goalie(CFG)
    assert g.act(belief("blue_0", (-2.5, 0.0, 0.0), (-2.2, 0.0)))[3] == 1.0
    assert g.act(belief("blue_0", (-2.5, 0.0, math.pi), (-2.8, 0.0)))[3] == -1.0


def team_beliefs(team, poses, ball):
    """Consistent beliefs of one team (every robot knows every teammate)."""
    names = [f"{team}_{i}" for i in range(len(poses))]
    return {a: belief(a, poses[i], ball, {b: poses[j][:2] for j, b in enumerate(names) if j != i})
            for i, a in enumerate(names)}


@pytest.mark.parametrize("ball", [(0.0, 0.0), (1.0, 1.0), (-2.0, -1.5), (0.0, 1.0)])
def test_team_policy_one_striker_one_goalie_per_team(ball):
    cfg = RoboCupConfig(field="spl2012", team_size=4)
    poses = [(-2.7, 0, 0), (-1.0, 1.0, 0), (0.5, -0.5, 0), (1.0, 1.0, 0)]  # (0, 1): tie of blue_1 and blue_3
    for team in ("blue", "red"):
        bs = team_beliefs(team, poses, ball)
        p = TeamPolicy(cfg)
        roles = {a: p.role(b) for a, b in bs.items()}
        assert roles[f"{team}_0"] == "goalie"
        assert list(roles.values()).count("striker") == 1
        field = {a: np.hypot(*(np.array(poses[int(a[-1])][:2]) - ball)) for a in bs if a[-1] != "0"}
        nearest = min(field, key=lambda a: (round(field[a], 9), a))
        assert roles[nearest] == "striker"
    assert {TeamPolicy(cfg).role(b) for b in team_beliefs("blue", poses, None).values()} == {"goalie", "search"}


def test_team_policy_supporters_spread_between_ball_and_own_goal():
    cfg = RoboCupConfig(field="spl2012", team_size=4)
    poses = [(-2.7, 0, 0), (-1.0, 1.0, 0), (0.5, -0.5, 0), (-1.0, -1.0, 0)]
    bs = team_beliefs("blue", poses, (1.0, 0.0))
    p = TeamPolicy(cfg)
    pts = {a: p.support_point(b) for a, b in bs.items() if p.role(b) == "support"}
    assert sorted(pts) == ["blue_1", "blue_3"]
    for pt in pts.values():
        assert pt[0] == pytest.approx((1.0 - HL) / 2)
    assert abs(pts["blue_1"][1] - pts["blue_3"][1]) == pytest.approx(p.support_spacing)


def striker_scores(seed):
    """One blue striker on oracle beliefs, ball 2 m in front of red's goal; everyone else far away."""
    env = OracleBelief(robocup_env.parallel_env(field="spl2012", team_size=2, max_cycles=600))
    rng = np.random.default_rng(seed)
    ball = np.array([HL - 2.0, rng.uniform(-0.5, 0.5)])
    r, ang = rng.uniform(0.8, 1.5), rng.uniform(-math.pi, math.pi)  # anywhere around the ball, also goal side
    opts = {"poses": {"blue_1": (*(ball + r * np.array([math.cos(ang), math.sin(ang)])), rng.uniform(-3, 3)),
                      "blue_0": (-2.5, 1.8, 0), "red_0": (-2.0, -1.8, 0), "red_1": (-1.0, 1.8, 0)},
            "ball": tuple(ball)}
    env.reset(seed=seed, options=opts)
    s = Striker(env.unwrapped.config)
    for _ in range(600):
        acts = {a: np.zeros(4, np.float32) for a in env.agents}
        acts["blue_1"] = s.act(env.belief("blue_1"))
        env.step(acts)
        if env.unwrapped.truth().score != (0, 0):
            return env.unwrapped.truth().score == (1, 0)
    return False


def test_striker_scores_from_two_metres():
    goals = [striker_scores(seed) for seed in range(5)]
    assert sum(goals) >= 4, goals


@pytest.mark.slow
def test_team_policy_beats_random_walkers():
    diff = []
    for seed in range(10):
        env = OracleBelief(robocup_env.parallel_env(field="spl2012", team_size=2, max_cycles=1500))
        env.reset(seed=seed)
        cfg = env.unwrapped.config
        assert not cfg.rules.end_on_goal
        pol = {a: (TeamPolicy(cfg) if a.startswith("blue") else RandomWalker(cfg)) for a in env.possible_agents}
        for i, a in enumerate(env.possible_agents):
            pol[a].reset(1000 * seed + i)
        while env.agents:
            env.step({a: pol[a].act(env.belief(a)) for a in env.agents})
        score = env.unwrapped.truth().score
        diff.append(score[0] - score[1])
    # measured: 27 over 10 seeds (per seed 3, 3, 5, 0, 2, 4, 0, 3, 5, 2); no seed lost
    assert sum(diff) >= 15, diff
    assert min(diff) >= 0, diff
