"""``robocup-match``: play one whole match and report score and estimation errors.

Example::

    robocup-match --seed 0 --video match.mp4

Both teams are driven by the chosen policy acting on the chosen estimator's beliefs.
The command prints the final score and each estimator's self-pose and ball errors
against ground truth, and writes a video (``.gif`` or ``.mp4``) when ``--video`` is
given.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from typing import Any

import robocup_env
from agents.scripted import RandomWalker
from estimators import CentralizedBelief, EKFBelief, FusedEKFBelief, MeanFusionBelief, OracleBelief

from .metrics import ErrorAccumulator

log = logging.getLogger("robocup.match")

ESTIMATORS = {"ekf": EKFBelief, "fused": FusedEKFBelief, "centralized": CentralizedBelief, "mean": MeanFusionBelief,
              "oracle": OracleBelief}
POLICIES = {"random": RandomWalker}


def run_match(config: Any = None, estimator: str = "ekf", policy: str = "random", seed: int = 0,
              steps: int | None = None, video: str | None = None, video_stride: int = 1,
              **overrides: Any) -> dict[str, Any]:
    """Play one match; returns score, steps, wall time and error summary.

    Args:
        config: base config (``RoboCupConfig``, mapping or None).
        estimator: key of :data:`ESTIMATORS`.
        policy: key of :data:`POLICIES`.
        seed: seed of the env and of each robot's policy (``seed * 100 + index``).
        steps: stop after this many steps (default: the whole match, ``max_cycles``).
        video: path of a ``.gif`` or ``.mp4`` to write, or None.
        video_stride: render every this many steps.
        **overrides: config overrides.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose one of {sorted(ESTIMATORS)}")
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; choose one of {sorted(POLICIES)}")
    if video is not None and not video.lower().endswith((".gif", ".mp4")):
        raise ValueError(f"video path must end in .gif or .mp4, got {video!r}")
    if video_stride < 1:
        raise ValueError(f"video_stride must be >= 1, got {video_stride}")
    base = robocup_env.parallel_env(render_mode="rgb_array" if video else None, config=config, **overrides)
    env = ESTIMATORS[estimator](base)
    cfg = base.config
    n_steps = cfg.max_cycles if steps is None else steps
    if n_steps < 1:
        raise ValueError(f"steps must be >= 1, got {n_steps}")
    policies = {a: POLICIES[policy](cfg) for a in env.possible_agents}
    for i, a in enumerate(env.possible_agents):
        policies[a].reset(seed * 100 + i)
    errors = ErrorAccumulator()
    writer = None
    if video:
        import imageio.v2 as imageio
        fps = max(1, round(1.0 / (cfg.dt * video_stride)))
        kwargs = {"macro_block_size": 1} if video.lower().endswith(".mp4") else {"loop": 0}
        writer = imageio.get_writer(video, fps=fps, **kwargs) if video.lower().endswith(".mp4") \
            else imageio.get_writer(video, duration=1000.0 / fps, **kwargs)
    t0 = time.perf_counter()
    env.reset(seed=seed)
    done_steps = 0
    try:
        for k in range(n_steps):
            if writer is not None and k % video_stride == 0:
                writer.append_data(env.render())
            actions = {a: policies[a].act(env.belief(a)) for a in env.agents}
            _, _, terms, truncs, _ = env.step(actions)
            done_steps += 1
            errors.add(base.truth(), env.beliefs, env.possible_agents)
            if not env.agents:
                break
    finally:
        if writer is not None:
            writer.close()
        env.close()
    truth = base.truth()
    return {
        "seed": seed,
        "estimator": estimator,
        "policy": policy,
        "team_size": cfg.team_size,
        "field": cfg.field.name,
        "steps": done_steps,
        "match_time_s": truth.time,
        "score": {"blue": truth.score[0], "red": truth.score[1]},
        "errors": errors.summary(),
        "wall_time_s": time.perf_counter() - t0,
        "video": video,
        "comm": env.comm_stats() if hasattr(env, "comm_stats") else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="robocup-match", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the env and the policies")
    parser.add_argument("--team-size", type=int, default=4, help="robots per team, 1..7")
    parser.add_argument("--field", default="spl", choices=sorted(robocup_env.FIELD_PRESETS),
                        help="spl: 9 x 6 m; spl2012: 6 x 4 m")
    parser.add_argument("--estimator", default="ekf", choices=sorted(ESTIMATORS),
                        help="the belief each robot's policy acts on (and whose errors are printed)")
    parser.add_argument("--policy", default="random", choices=sorted(POLICIES), help="the source study's random walker")
    parser.add_argument("--steps", type=int, default=None, help="default: the whole match (max_cycles)")
    parser.add_argument("--max-cycles", type=int, default=6000, help="steps of dt = 0.1 s (6000: a 10-minute half)")
    parser.add_argument("--sensor-mode", default="camera", choices=["camera", "global_eye"],
                        help="camera cone, or the source study's field-frame measurements")
    parser.add_argument("--video", default=None, help="write a .gif or .mp4 of the match")
    parser.add_argument("--video-stride", type=int, default=1, help="render every N steps")
    parser.add_argument("--json", default=None, help="also write the result as JSON here")
    args = parser.parse_args(argv)
    if args.video:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        result = run_match(estimator=args.estimator, policy=args.policy, seed=args.seed, steps=args.steps,
                           video=args.video, video_stride=args.video_stride, team_size=args.team_size,
                           field=args.field, max_cycles=args.max_cycles, sensor_mode=args.sensor_mode)
    except ValueError as exc:
        print(f"robocup-match: error: {exc}", file=sys.stderr)
        return 2
    s, e = result["score"], result["errors"]
    print(f"{result['team_size']} v {result['team_size']} on '{result['field']}', seed {result['seed']}, "
          f"{result['steps']} steps ({result['match_time_s']:.1f} s of play, {result['wall_time_s']:.1f} s wall)")
    print(f"final score: blue {s['blue']} - {s['red']} red")
    print(f"estimator '{result['estimator']}': self-pose RMSE {e['self_pos_rmse_m']:.3f} m / "
          f"{e['self_heading_rmse_deg']:.2f} deg, ball RMSE {e['ball_rmse_m']:.3f} m, "
          f"ball availability {100 * e['ball_availability']:.1f} %")
    if result["comm"]:
        c = result["comm"]
        print(f"radio: {c['sent']} messages sent, {c['delivered']} delivered, {c['lost']} lost, {c['late']} late, "
              f"{c['rejected']} rejected; budget {c['budget']} per team, {c['used']} used")
    if result["video"]:
        print(f"video: {result['video']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
