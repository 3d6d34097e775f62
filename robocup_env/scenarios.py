"""Named starts: team sizes, rules and spawn distributions for training and evaluation.

``robocup_env.parallel_env(scenario="striker")`` (or the config field ``scenario``)
applies the scenario's :attr:`Scenario.overrides` under the caller's own overrides, and
the env draws the scenario's spawn at every reset from the episode's seeded generator
(its own stream, spawned from the reset seed beside the motion and sensor streams: the
same seed gives the same spawn, and ``reset(seed=None)`` continues the stream). Poses and
ball given in ``reset(options=...)`` still win over the spawn, object by object.

* ``empty_goal`` (1 v 0): blue_0 (a striker) and the ball spawned in red's half (see
  below), no opponent; ends at the goal, ``max_cycles=300``.
* ``striker`` (1 v 1): as ``empty_goal`` plus red_0, the keeper, at its kick-off place
  in front of the red goal; ends at a goal, ``max_cycles=400``.
* ``1v1``, ``2v1``, ``4v4``: the ordinary kick-off formation (index 0 of each team at
  its keeper place), a full match.

Spawn of ``empty_goal`` and ``striker`` (``hl``, ``hw``: half the field's length and
width; field frame, blue attacks +x): the ball at rest with x ~ U(0.15 hl, 0.65 hl),
y ~ U(-0.5 hw, 0.5 hw); blue_0 with x ~ U(0.05 hl, 0.75 hl), y ~ U(-0.7 hw, 0.7 hw),
heading ~ U(-pi, pi), drawn again (the same stream) while its footprint is within
0.05 m of the ball. Scenarios keep the sparse reward; pass ``reward_mode="shaped"``
for training.

Evaluation seeds: every scenario's :attr:`Scenario.eval_seeds` is :data:`EVAL_SEEDS`,
the 50 seeds 10_000 .. 10_049; train on seeds outside that range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from .config import RoboCupConfig
from .field import Field
from .rules import kickoff_formation

__all__ = ["Scenario", "SCENARIOS", "EVAL_SEEDS"]

#: the fixed evaluation seeds of every scenario
EVAL_SEEDS: tuple[int, ...] = tuple(range(10_000, 10_050))

#: spawn options in the form of ``reset(options=...)``: {"poses": {agent: (x, y, theta)}, "ball": (x, y)}
Spawn = dict[str, Any]


@dataclass(frozen=True)
class Scenario:
    """A named start.

    Attributes:
        name: the key in :data:`SCENARIOS`.
        description: one line for tables and ``--help``.
        overrides: config overrides it applies (``make_config`` keys: ``team_size``,
            ``max_cycles``, ``"rules.end_on_goal"``, ...), under the caller's own.
        placer: ``placer(config, field, rng) -> Spawn`` drawing the start from ``rng``
            (reset-options form; objects it leaves out get the kick-off formation), or
            None for the ordinary kick-off.
        eval_seeds: fixed seeds for evaluation.
    """

    name: str
    description: str
    overrides: Mapping[str, Any]
    placer: Callable[[RoboCupConfig, Field, np.random.Generator], Spawn] | None = None
    eval_seeds: tuple[int, ...] = EVAL_SEEDS

    def __post_init__(self) -> None:
        object.__setattr__(self, "overrides", MappingProxyType(dict(self.overrides)))

    @property
    def team_sizes(self) -> tuple[int, int]:
        """(n_blue, n_red) of this scenario."""
        m = self.overrides["team_size"]
        return (m, m) if isinstance(m, int) else tuple(m)

    def spawn(self, config: RoboCupConfig, field: Field, rng: np.random.Generator) -> Spawn:
        """This reset's start drawn from ``rng`` (empty for the ordinary kick-off)."""
        return {} if self.placer is None else self.placer(config, field, rng)


def _striker_and_ball(config: RoboCupConfig, field: Field, rng: np.random.Generator) -> Spawn:
    """blue_0 and the ball in red's half (the distributions of the module docstring)."""
    fc = config.field
    hl, hw = fc.half_length, fc.half_width
    ball = (rng.uniform(0.15 * hl, 0.65 * hl), rng.uniform(-0.5 * hw, 0.5 * hw))
    clearance = config.robot.radius + config.ball.radius + 0.05
    for _ in range(1000):
        x, y, th = rng.uniform(0.05 * hl, 0.75 * hl), rng.uniform(-0.7 * hw, 0.7 * hw), rng.uniform(-math.pi, math.pi)
        if math.hypot(x - ball[0], y - ball[1]) >= clearance:
            return {"poses": {"blue_0": (x, y, th)}, "ball": ball}
    raise RuntimeError("no striker spawn clear of the ball in 1000 draws")  # needs a field smaller than a robot


def _striker_and_keeper(config: RoboCupConfig, field: Field, rng: np.random.Generator) -> Spawn:
    """:func:`_striker_and_ball` plus red_0 at its kick-off place in front of its goal."""
    out = _striker_and_ball(config, field, rng)
    poses, _ = kickoff_formation(config, "blue")
    out["poses"]["red_0"] = tuple(poses[config.agent_names.index("red_0")])
    return out


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("empty_goal", "one blue striker and the ball in red's half, no opponent; ends at the goal",
             {"team_size": (1, 0), "max_cycles": 300, "rules.end_on_goal": True}, _striker_and_ball),
    Scenario("striker", "one blue striker and the ball in red's half against red's keeper; ends at a goal",
             {"team_size": (1, 1), "max_cycles": 400, "rules.end_on_goal": True}, _striker_and_keeper),
    Scenario("1v1", "1 v 1 from the ordinary kick-off formation, a full match", {"team_size": 1}),
    Scenario("2v1", "2 v 1 from the ordinary kick-off formation, a full match", {"team_size": (2, 1)}),
    Scenario("4v4", "4 v 4 from the ordinary kick-off formation, a full match", {"team_size": 4}),
)}


def _get(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise ValueError(f"invalid config: scenario={name!r} (unknown; choose one of {sorted(SCENARIOS)})")
    return SCENARIOS[name]


def scenario_overrides(name: str) -> dict[str, Any]:
    """The config overrides of scenario ``name``.

    Raises:
        ValueError: for an unknown name, listing the known ones.
    """
    return dict(_get(name).overrides)


def check_scenario(config: RoboCupConfig) -> None:
    """Check that ``config.scenario`` is known and ``config``'s team sizes are its own.

    Raises:
        ValueError: for an unknown name, or team sizes that differ from the scenario's
            (build scenario configs with ``make_config(scenario=...)``).
    """
    sc = _get(config.scenario)
    if config.team_sizes != sc.team_sizes:
        raise ValueError(f"invalid config: scenario={config.scenario!r} with team_size={config.team_size!r} "
                         f"(the scenario is {sc.team_sizes[0]} v {sc.team_sizes[1]}; build it with "
                         f"make_config(scenario={config.scenario!r}) or parallel_env(scenario=...))")
