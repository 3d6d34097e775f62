"""``robocup-match``: play one whole match, each team its own policy and estimator.

Example::

    robocup-match --seed 0 --video match.mp4 --video-stride 2

By default a full 4 v 4 match (6000 steps, a 10-minute half) of :class:`agents.TeamPolicy`
on fused beliefs (:class:`estimators.FusedEKFBelief`, blue) against ``TeamPolicy`` on
per-robot EKF beliefs (:class:`estimators.EKFBelief`, red), both estimators running on
the same raw steps (:class:`estimators.TeamBeliefs`). It prints the score, the possession
share, each team's estimation errors against ground truth and the radio's statistics of
the team that uses it, and with ``--video`` writes a ``.gif`` or ``.mp4`` with belief
overlays: for each team one robot's estimates with 2-sigma ellipses (yellow: itself,
orange: the ball, light blue: teammates, pink: opponents) and, for the fused team, a
line to each teammate coloured from green (trusted) to red (flagged) labelled with its
trust value.

:func:`play_match` is the runner behind it and behind ``python -m benchmarks.policies``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

import robocup_env
from agents import BallChaser, Goalie, Policy, RandomWalker, Striker, TeamPolicy
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief, TeamBeliefs
from estimators.compile_cache import say_if_compiling

from .metrics import ErrorAccumulator

#: estimator names -> belief-wrapper class; "raw": no estimator (policies get raw observations)
ESTIMATORS = {"fused": FusedEKFBelief, "ekf": EKFBelief, "centralized": CentralizedBelief, "mean": MeanFusionBelief,
              "oracle": OracleBelief, "raw": None}
#: scripted policy names -> class (built as ``cls(config)``, one per robot)
POLICIES = {"team": TeamPolicy, "random": RandomWalker, "chaser": BallChaser, "striker": Striker, "goalie": Goalie}
TEAMS = ("blue", "red")
#: m between the ball and the nearest robot's centre within which that robot's team has the ball
POSSESSION_RADIUS = 0.5


def policy_factory(name: str, config) -> Callable[[str], Policy]:
    """agent -> a fresh policy for the robot: a scripted name of :data:`POLICIES`, or the
    path of a model saved by ``agents.save_model`` (played by ``agents.SB3Policy``, one
    instance shared by the team; it encodes beliefs with its own training layout, and a
    model trained on raw observations plays with estimator ``"raw"`` on the match env's
    observations, which :func:`play_match` then puts in the model's ``observation_frame``).

    Raises:
        ValueError: neither a scripted name nor an existing file.
    """
    if name in POLICIES:
        cls = POLICIES[name]
        return lambda agent: cls(config)
    if not os.path.isfile(name):
        raise ValueError(f"unknown policy {name!r}: a scripted name ({', '.join(sorted(POLICIES))}) or the path "
                         f"of a saved stable-baselines3 model")
    try:
        from agents import SB3Policy
    except ImportError as exc:
        raise ValueError(f"policy {name!r} is a model file, which needs agents.SB3Policy and the rl extra "
                         f"(pip install -e '.[rl]'): {exc}") from exc
    model = SB3Policy(name)
    return lambda agent: model


def _act(policy, obs: np.ndarray, belief) -> np.ndarray:
    """The policy's action on the belief, or (``belief`` None: a raw team) on the raw
    observation vector (``SB3Policy.act_batch``)."""
    return policy.act(belief) if belief is not None else policy.act_batch(obs[None])[0]


@dataclass
class MatchRecord:
    """One match: its result (JSON-ready) and each team's error accumulator (None: raw)."""

    result: dict[str, Any]
    errors: dict[str, ErrorAccumulator | None] = field(default_factory=dict)


class Progress:
    """A text progress bar on stderr (``[#####.....] 50 % 3000/6000 steps``)."""

    def __init__(self, total: int, enabled: bool = True, width: int = 30) -> None:
        self.total, self.enabled, self.width = max(total, 1), enabled, width
        self._shown = -1

    def update(self, done: int) -> None:
        pct = int(100 * done / self.total)
        if not self.enabled or pct == self._shown:
            return
        self._shown = pct
        full = self.width * done // self.total
        sys.stderr.write(f"\r[{'#' * full}{'.' * (self.width - full)}] {pct:3d} % {done}/{self.total} steps")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and 0 <= self._shown < 100:
            sys.stderr.write("\n")


def _trust_labels(env: TeamBeliefs, team: str):
    """Overlay: the trust value of each teammate of ``team``'s overlay robot, by its estimate."""
    fonts: list = []

    def draw(canvas) -> None:
        est = env.estimator(team)
        agent = est.overlay_agent
        if agent not in env.beliefs:
            return
        import pygame
        if not fonts:
            fonts.append(pygame.font.Font(None, 20))
        b = env.beliefs[agent]
        for mate, t in b.trust.items():
            e = b.teammates.get(mate)
            if e is None:
                continue
            x, y = canvas.px(*e.mean[:2])
            label = fonts[0].render(f"{t:.2f}", True, (int(255 * (1 - t)), int(255 * t), 0), (0, 0, 0))
            canvas.surface.blit(label, (x + 10, y - 22))
    return draw


def _video_writer(path: str, fps: int):
    import imageio.v2 as imageio
    if path.lower().endswith(".mp4"):
        return imageio.get_writer(path, fps=fps, macro_block_size=1)
    return imageio.get_writer(path, duration=1000.0 / fps, loop=0)


def _possessor(truth, n_blue: int) -> int:
    """0 blue, 1 red: the team of the robot nearest the ball if within POSSESSION_RADIUS, else -1."""
    d = np.hypot(*(truth.poses[:, :2] - truth.ball[:2]).T)
    k = int(np.argmin(d))
    return -1 if d[k] > POSSESSION_RADIUS else int(k >= n_blue)


def play_match(config: Any = None, blue: tuple[str, str] = ("team", "fused"), red: tuple[str, str] = ("team", "ekf"),
               seed: int = 0, steps: int | None = None, video: str | None = None, video_stride: int = 1,
               overlay: bool = True, progress: bool = False, **overrides: Any) -> MatchRecord:
    """Play one match, each team ``(policy, estimator)``; see :func:`run_match` for the result.

    Args:
        config: base config (``RoboCupConfig``, mapping or None).
        blue, red: each team's policy (a :data:`POLICIES` name or a saved SB3 model path)
            and estimator (a :data:`ESTIMATORS` name; ``"raw"`` only for SB3 models).
        seed: seed of the env and of each robot's policy (``seed * 100 + agent index``).
        steps: stop after this many steps (default: the whole match, ``max_cycles``).
        video: path of a ``.gif`` or ``.mp4`` to write, or None.
        video_stride: render every this many steps.
        overlay: draw the belief overlays in the video.
        progress: show a progress bar on stderr.
        **overrides: config overrides.

    Raises:
        ValueError: an unknown policy or estimator, a scripted policy on ``"raw"``, a bad
            video path, stride or step count (and the env's own config errors).
    """
    sides = {"blue": tuple(blue), "red": tuple(red)}
    for team, (pol, est) in sides.items():
        if est not in ESTIMATORS:
            raise ValueError(f"unknown estimator {est!r} for {team}; choose one of {sorted(ESTIMATORS)}")
        if est == "raw" and pol in POLICIES:
            raise ValueError(f"{team}: the scripted policy {pol!r} acts on beliefs; estimator 'raw' is for SB3 models")
    if video is not None and not video.lower().endswith((".gif", ".mp4")):
        raise ValueError(f"video path must end in .gif or .mp4, got {video!r}")
    if video_stride < 1:
        raise ValueError(f"video_stride must be >= 1, got {video_stride}")
    frames = {policy_factory(pol, None)(team).config.observation_frame for team, (pol, est) in sides.items()
              if est == "raw"}
    if len(frames) > 1:
        raise ValueError(f"the two raw-observation models were trained in different observation frames {sorted(frames)}")
    if frames and "observation_frame" not in overrides:
        overrides["observation_frame"] = frames.pop()  # raw observations as the model saw them
    base = robocup_env.parallel_env(render_mode="rgb_array" if video else None, config=config, **overrides)
    cfg = base.config
    n_steps = cfg.max_cycles if steps is None else steps
    if n_steps < 1:
        raise ValueError(f"steps must be >= 1, got {n_steps}")
    makers = {team: policy_factory(pol, cfg) for team, (pol, _) in sides.items()}
    env = TeamBeliefs(base, {team: ESTIMATORS[est] for team, (_, est) in sides.items()})
    if not overlay:
        base.clear_overlays()
    else:
        for team in TEAMS:
            est = env.estimator(team)
            if est is not None and est.uses_radio:
                base.add_overlay(_trust_labels(env, team))
    agents = env.possible_agents
    team_of = {a: a.split("_")[0] for a in agents}
    policies = {a: makers[team_of[a]](a) for a in agents}
    for i, a in enumerate(agents):
        policies[a].reset(seed * 100 + i)
    errors = {team: None if sides[team][1] == "raw" else ErrorAccumulator() for team in TEAMS}
    members = {team: [a for a in agents if team_of[a] == team] for team in TEAMS}
    n_blue = len(members["blue"])
    possession = np.zeros(2, dtype=int)
    writer = _video_writer(video, max(1, round(1.0 / (cfg.dt * video_stride)))) if video else None
    bar = Progress(n_steps, progress)
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    done = 0
    try:
        while done < n_steps and env.agents:
            if writer is not None and done % video_stride == 0:
                writer.append_data(env.render())
            actions = {a: _act(policies[a], obs[a], None if sides[team_of[a]][1] == "raw" else env.belief(a))
                       for a in env.agents}
            obs, *_ = env.step(actions)
            done += 1
            truth = base.truth()
            for team, acc in errors.items():
                if acc is not None:
                    acc.add(truth, env.beliefs, agents, only=members[team])
            k = _possessor(truth, n_blue)
            if k >= 0:
                possession[k] += 1
            bar.update(done)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        env.close()
    truth = base.truth()
    comm = env.comm_stats()
    held = max(int(possession.sum()), 1)
    teams = {team: {"policy": sides[team][0], "estimator": sides[team][1], "robots": len(members[team]),
                    "goals": int(truth.score[k]), "possession": float(possession[k] / held),
                    "errors": None if errors[team] is None else errors[team].summary(), "comm": comm.get(team)}
             for k, team in enumerate(TEAMS)}
    result = {"seed": seed, "field": cfg.field.name, "observation_frame": cfg.observation_frame,
              "steps": done, "match_time_s": float(truth.time),
              "score": {"blue": int(truth.score[0]), "red": int(truth.score[1])}, "teams": teams,
              "wall_time_s": time.perf_counter() - t0, "video": video}
    return MatchRecord(result, errors)


def run_match(config: Any = None, blue: tuple[str, str] = ("team", "fused"), red: tuple[str, str] = ("team", "ekf"),
              **kwargs: Any) -> dict[str, Any]:
    """Play one match (:func:`play_match`) and return its result: ``seed``, ``field``,
    ``observation_frame``, ``steps``, ``match_time_s``, ``score`` ({"blue", "red"}), ``wall_time_s``, ``video``
    and per team ``teams[team]``: ``policy``, ``estimator``, ``robots``, ``goals``,
    ``possession`` (share of the steps in which some robot was within
    :data:`POSSESSION_RADIUS` of the ball that the team's robot was the nearest),
    ``errors`` (:meth:`ErrorAccumulator.summary` of its robots' beliefs, None when raw)
    and ``comm`` (its radio counts when its estimator uses the radio, else None)."""
    return play_match(config, blue, red, **kwargs).result


def parse_team_size(text: str):
    """``"4"`` -> 4, ``"2,1"`` -> (2, 1) (blue, red)."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        sizes = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"team size must be N or N_BLUE,N_RED, got {text!r}") from None
    if len(sizes) == 1:
        return sizes[0]
    if len(sizes) == 2:
        return tuple(sizes)
    raise argparse.ArgumentTypeError(f"team size must be N or N_BLUE,N_RED, got {text!r}")


def format_errors(e: dict | None) -> str:
    if e is None:
        return "no estimator (raw observations)"
    return (f"self-pose RMSE {e['self_pos_rmse_m']:.3f} m / {e['self_heading_rmse_deg']:.2f} deg, ball RMSE "
            f"{e['ball_rmse_m']:.3f} m, ball availability {100 * e['ball_availability']:.1f} %, "
            f"ball GOSPA {e['ball_gospa_m2']:.3f} m^2")


def print_result(r: dict) -> None:
    t = r["teams"]
    print(f"{t['blue']['robots']} v {t['red']['robots']} on '{r['field']}', seed {r['seed']}, {r['steps']} steps "
          f"({r['match_time_s']:.1f} s of play, {r['wall_time_s']:.1f} s wall)")
    print(f"blue: {t['blue']['policy']} on {t['blue']['estimator']}; red: {t['red']['policy']} on {t['red']['estimator']}")
    print(f"final score: blue {r['score']['blue']} - {r['score']['red']} red")
    print(f"possession: blue {100 * t['blue']['possession']:.0f} % - {100 * t['red']['possession']:.0f} % red")
    for team in TEAMS:
        print(f"{team} estimator '{t[team]['estimator']}': {format_errors(t[team]['errors'])}")
    for team in TEAMS:
        c = t[team]["comm"]
        if c:
            print(f"{team} radio: {c['sent']} messages sent, {c['refused']} refused, {c['delivered']} delivered, "
                  f"{c['lost']} lost, {c['late']} late; budget {c['budget']}, {c['used']} used")
    if r["video"]:
        print(f"video: {r['video']}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robocup-match", description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0, help="seed of the env and the policies")
    p.add_argument("--team-size", type=parse_team_size, default=4, help="robots per team, or N_BLUE,N_RED")
    p.add_argument("--field", default="spl", choices=sorted(robocup_env.FIELD_PRESETS), help="spl: 9 x 6 m; spl2012: 6 x 4 m")
    for team, pol, est in (("blue", "team", "fused"), ("red", "team", "ekf")):
        p.add_argument(f"--{team}-policy", default=pol, help=f"{team}'s policy: {', '.join(POLICIES)} or an SB3 model file")
        p.add_argument(f"--{team}-estimator", default=est, choices=list(ESTIMATORS), help=f"{team}'s estimator")
    p.add_argument("--policy", default=None, help="both teams' policy (overrides --blue-policy and --red-policy)")
    p.add_argument("--estimator", default=None, choices=list(ESTIMATORS), help="both teams' estimator")
    p.add_argument("--steps", type=int, default=None, help="default: the whole match (max_cycles)")
    p.add_argument("--max-cycles", type=int, default=6000, help="steps of dt = 0.1 s (6000: a 10-minute half)")
    p.add_argument("--sensor-mode", default="camera", choices=["camera", "global_eye"])
    p.add_argument("--head-mode", default="fixed", choices=["fixed", "scan", "commanded"],
                   help="camera.head_mode; commanded: the policies steer the head (TeamPolicy looks at the ball and scans)")
    p.add_argument("--video", default=None, help="write a .gif or .mp4 of the match with belief overlays")
    p.add_argument("--video-stride", type=int, default=1, help="render every N steps")
    p.add_argument("--no-overlay", action="store_true", help="video without the belief overlays")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", default=None, help="also write the result as JSON here")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.video:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    say_if_compiling("robocup-match")
    blue = (args.policy or args.blue_policy, args.estimator or args.blue_estimator)
    red = (args.policy or args.red_policy, args.estimator or args.red_estimator)
    try:
        result = run_match(blue=blue, red=red, seed=args.seed, steps=args.steps, video=args.video,
                           video_stride=args.video_stride, overlay=not args.no_overlay, progress=not args.no_progress,
                           team_size=args.team_size, field=args.field, max_cycles=args.max_cycles,
                           sensor_mode=args.sensor_mode, **{"camera.head_mode": args.head_mode})
    except ValueError as exc:
        print(f"robocup-match: error: {exc}", file=sys.stderr)
        return 2
    print_result(result)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
