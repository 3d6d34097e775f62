"""Yardsticks of the estimation benchmark: what the cameras allow, without any estimator.

Run with the estimation benchmark::

    python -m benchmarks.estimation --seeds 0-19 --steps 1000 --yardsticks [--estimators none]

On the same seeds and truth-driven trajectories as the benchmark (both teams
random-walk on the truth, :func:`truth_driven_steps`), per robot-step:

* ``own_see``: the robot's own camera *truly* detects the ball: one of its ball
  detections, placed in the field from the robot's **true** pose, lies within
  ``gate_sigmas`` (4) standard deviations of the true ball (squared Mahalanobis distance
  <= 16 under the detection's own covariance carried to the field frame, J R J' with J
  the Jacobian of (range, bearing) -> (x, y), which has the ray and the lateral
  direction as axes, variances sigma_r^2 and (range sigma_bearing)^2). Ghost balls rarely pass this gate.
* ``team_see``: some robot of its team (itself included: the pooled cameras) does.
* ``own_memory``: "perfect memory" availability: the true ball position at the robot's
  last true detection lies within ``memory_radius`` (0.5 m) of the true ball now (the
  benchmark's availability radius); never seen counts as unavailable.
* ``team_memory``: the same with the team's pooled detections (the last true detection
  by any robot of the team).
* ``event_memory``: event-triggered perfect memory. Each robot broadcasts its latest
  true sighting (position and time) only when that position moved more than
  ``broadcast_distance`` (0.3 m) from its previous broadcast (its first sighting always
  qualifies), at most once per ``broadcast_interval`` (1 s); messages arrive instantly at
  every teammate. A robot remembers the newest (by sighting time) of its own sighting and
  its teammates' broadcasts. ``event_msgs_per_s_per_team`` counts these messages per
  second of play per team.

The shares are fractions in [0, 1]; ``team_see >= own_see`` and every memory share is at
least the matching see share by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import robocup_env
from agents.scripted import RandomWalker
from estimators.percepts import Percepts, read_percepts
from estimators.wrappers import truth_beliefs

__all__ = ["YardstickParams", "truth_driven_steps", "true_ball_sightings", "yardsticks", "format_yardsticks", "YARDSTICK_KEYS"]

YARDSTICK_KEYS = ("own_see", "team_see", "own_memory", "team_memory", "event_memory")


@dataclass(frozen=True)
class YardstickParams:
    """Thresholds of the yardsticks (see the module docstring).

    Attributes:
        gate_sigmas: a detection is a true sighting within this many standard deviations.
        memory_radius: a remembered ball is available within this distance (m).
        broadcast_distance: a robot re-broadcasts when its sighting moved farther (m).
        broadcast_interval: minimum time between two broadcasts of one robot (s).
    """

    gate_sigmas: float = 4.0
    memory_radius: float = 0.5
    broadcast_distance: float = 0.3
    broadcast_interval: float = 1.0

    def __post_init__(self) -> None:
        for name in ("gate_sigmas", "memory_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"invalid YardstickParams: {name}={v!r} (must be a finite number > 0)")
        for name in ("broadcast_distance", "broadcast_interval"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"invalid YardstickParams: {name}={v!r} (must be a finite number >= 0)")


def truth_driven_steps(env, seed: int, steps: int):
    """Play one seed of the benchmark: every robot runs a :class:`RandomWalker` (seeded
    ``seed * 100 + index``) on the truth; ``env`` is a robocup env, possibly wrapped.

    Yields:
        ``(obs, infos)`` after each of at most ``steps`` steps (the episode may end first).
    """
    base = env.unwrapped
    agents = env.possible_agents
    walkers = {a: RandomWalker(base.config) for a in agents}
    for i, a in enumerate(agents):
        walkers[a].reset(seed * 100 + i)
    env.reset(seed=seed)
    for _ in range(steps):
        tb = truth_beliefs(base.truth(), agents)
        obs, _, _, _, infos = env.step({a: walkers[a].act(tb[a]) for a in env.agents})
        yield obs, infos
        if not env.agents:
            break


def true_ball_sightings(percepts: Percepts, poses: np.ndarray, ball: np.ndarray, gate_sigmas: float = 4.0) -> np.ndarray:
    """Which robots truly detect the ball in this frame.

    Args:
        percepts: every robot's percepts (N robots).
        poses: (N, 3) true poses (m, m, rad; field frame).
        ball: (2,) true ball position (m, field frame).
        gate_sigmas: gate in standard deviations.

    Returns:
        (N,) bool: some ball detection of that robot, placed from its true pose, lies within
        the gate of the true ball (Mahalanobis under the detection's covariance in the field frame).
    """
    if percepts.mode == "global_eye":
        seen = percepts.ge_ball[:, 0] > 0.5
        e = percepts.ge_ball[:, 1:3] - ball[:2]
        m2 = np.einsum("ni,nij,nj->n", e, np.linalg.inv(percepts.ge_ball_R), e)
        return seen & (m2 <= gate_sigmas ** 2)
    r, b = percepts.ball_z[..., 0], percepts.ball_z[..., 1]  # (N, S)
    phi = poses[:, 2:3] + b
    c, s = np.cos(phi), np.sin(phi)
    e = np.stack([poses[:, :1] + r * c - ball[0], poses[:, 1:2] + r * s - ball[1]], axis=-1)  # (N, S, 2)
    # P = J R J' with R = diag(var_r, var_b) has the ray direction (c, s) and the lateral
    # direction (-s, c) as axes, variances var_r and r^2 var_b: e' P^-1 e in that basis
    along, lateral = e[..., 0] * c + e[..., 1] * s, -e[..., 0] * s + e[..., 1] * c
    var = percepts.ball_var
    m2 = along ** 2 / var[..., 0] + lateral ** 2 / (np.maximum(r, 1e-3) ** 2 * var[..., 1])
    return np.any(percepts.ball_seen & (m2 <= gate_sigmas ** 2), axis=1)


class _Memories:
    """The remembered balls of one seed (N robots, teams by name prefix)."""

    def __init__(self, agents: list[str], params: YardstickParams) -> None:
        self.p = params
        n = len(agents)
        team = np.array([a.split("_")[0] for a in agents])
        self.mates = team[:, None] == team[None, :]  # (N, N), itself included
        self.own_pos, self.own_t = np.full((n, 2), np.nan), np.full(n, -np.inf)
        self.b_pos, self.b_t = np.full((n, 2), np.nan), np.full(n, -np.inf)  # last broadcast: sighting, its time
        self.b_sent = np.full(n, -np.inf)  # when it was sent
        self.messages = 0

    def step(self, time: float, seen: np.ndarray, ball: np.ndarray) -> dict[str, np.ndarray]:
        """Update with this step's true sightings (N,) and return per-robot (N,) indicators."""
        self.own_pos[seen], self.own_t[seen] = ball[:2], time
        moved = ~(np.hypot(*(self.own_pos - self.b_pos).T) <= self.p.broadcast_distance)  # NaN (never sent): moved
        send = np.isfinite(self.own_t) & moved & (time - self.b_sent >= self.p.broadcast_interval - 1e-9)
        self.b_pos[send], self.b_t[send], self.b_sent[send] = self.own_pos[send], self.own_t[send], time
        self.messages += int(send.sum())
        team_seen = (self.mates & seen[None, :]).any(axis=1)
        team_t = np.where(self.mates, self.own_t[None, :], -np.inf)  # (N, N) sighting times of the team
        latest = np.argmax(team_t, axis=1)
        team_pos = np.where(np.isfinite(team_t.max(axis=1))[:, None], self.own_pos[latest], np.nan)
        heard_t = np.where(self.mates & ~np.eye(len(seen), dtype=bool), self.b_t[None, :], -np.inf)
        heard = np.argmax(heard_t, axis=1)
        use_heard = heard_t[np.arange(len(seen)), heard] > self.own_t
        event_pos = np.where(use_heard[:, None], self.b_pos[heard], self.own_pos)

        def near(pos):
            return np.hypot(*(pos - ball[:2]).T) <= self.p.memory_radius  # NaN: unavailable

        return {"own_see": seen, "team_see": team_seen, "own_memory": near(self.own_pos), "team_memory": near(team_pos),
                "event_memory": near(event_pos)}


def _one_seed(seed: int, steps: int, params: YardstickParams, overrides: dict) -> dict:
    env = robocup_env.parallel_env(team_size=4, max_cycles=steps, **overrides)
    agents, layout, dt = env.possible_agents, env.layout, env.config.dt
    mem = _Memories(agents, params)
    sums = dict.fromkeys(YARDSTICK_KEYS, 0)
    n_steps = 0
    for obs, _ in truth_driven_steps(env, seed, steps):
        truth = env.truth()
        percepts = read_percepts(np.array([obs[a] for a in agents], dtype=np.float64), layout, dt)
        seen = true_ball_sightings(percepts, truth.poses, truth.ball[:2], params.gate_sigmas)
        for k, v in mem.step(truth.time, seen, truth.ball).items():
            sums[k] += int(v.sum())
        n_steps += 1
    robot_steps = max(n_steps * len(agents), 1)
    seconds = n_steps * dt
    return {"seed": seed, **{k: sums[k] / robot_steps for k in YARDSTICK_KEYS},
            "event_messages": mem.messages, "seconds": seconds,
            "event_msgs_per_s_per_team": mem.messages / (2 * seconds) if seconds else float("nan")}


def yardsticks(seeds: list[int], steps: int, params: YardstickParams | None = None, **overrides) -> dict:
    """The yardsticks over ``seeds`` (``steps`` steps each; env ``overrides`` as for
    ``robocup_env.parallel_env``): the shares of :data:`YARDSTICK_KEYS` pooled over every
    robot-step of every seed, ``event_msgs_per_s_per_team``, and ``per_seed`` rows."""
    params = params or YardstickParams()
    per_seed = [_one_seed(s, steps, params, overrides) for s in seeds]
    w = np.array([r["seconds"] for r in per_seed])
    out = {k: float(np.average([r[k] for r in per_seed], weights=w)) for k in YARDSTICK_KEYS}
    out["event_msgs_per_s_per_team"] = sum(r["event_messages"] for r in per_seed) / (2 * w.sum())
    return {**out, "params": vars(params).copy(), "per_seed": per_seed}


def format_yardsticks(y: dict) -> str:
    """The yardsticks as printed lines (percentages)."""
    return (f"yardsticks (no estimator): own camera sees the ball {100 * y['own_see']:.1f} %, some teammate "
            f"{100 * y['team_see']:.1f} %;\n  perfect memory (within {y['params']['memory_radius']:g} m): own "
            f"{100 * y['own_memory']:.1f} %, pooled team {100 * y['team_memory']:.1f} %, event-triggered "
            f"{100 * y['event_memory']:.1f} % at {y['event_msgs_per_s_per_team']:.2f} msg/s/team")
