"""The ``train`` stage's command line: ``python -m pipeline train`` (a thin shell).

The work is :func:`pipeline.controllers.ppo_train.train` (imported on use, so that other stages
do not load torch). After training it exports the policy (``--export``, default
``controller.ppo_policy``) and flies it and the LQR on the same seeded validation episodes with
:func:`pipeline.dynamics.step`, writing ``validation.yaml`` into the run directory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.config import REPO_ROOT, load_config
from pipeline.controllers.ppo import policy_path
from pipeline.rundir import write_yaml_atomic


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", type=Path, help="run directory (default runs/train/ppo-seed<SEED>)")
    p.add_argument("--config", type=Path, help="YAML file overlaying configs/default.yaml")
    p.add_argument("--seed", type=int, help="training seed (overrides ppo.seed)")
    p.add_argument("--timesteps", type=int, help="timestep budget (overrides ppo.total_timesteps)")
    p.add_argument("--resume", action="store_true", help="continue from the run's checkpoint")
    p.add_argument("--force", action="store_true", help="start afresh over an existing run")
    p.add_argument(
        "--export", type=Path, help="policy file to write (default controller.ppo_policy)"
    )
    p.add_argument("--no-export", action="store_true", help="do not write the policy file")
    p.add_argument(
        "--validate-only", action="store_true", help="only fly the policy file and the LQR"
    )


def run_cli(args: argparse.Namespace) -> int:
    from pipeline.controllers.ppo_train import compare_with_lqr, export, train

    overrides = {"ppo": {"seed": args.seed}} if args.seed is not None else None
    cfg = load_config(args.config, overrides)
    run_dir = args.run or Path("runs/train") / f"ppo-seed{cfg.ppo.seed}"
    target = args.export or policy_path(cfg.controller)
    if args.validate_only:
        from pipeline.controllers.ppo import load_policy

        report = compare_with_lqr(cfg, load_policy(target), cfg.ppo.eval_episodes)
    else:
        res = train(
            cfg, run_dir, resume=args.resume, force=args.force, total_timesteps=args.timesteps
        )
        print(
            f"{run_dir}: {res.timesteps} timesteps in {res.wall_s:.0f} s; "
            f"criterion met: {res.criterion_met}"
        )
        if not args.no_export:
            export(res, cfg, target)
            print(f"wrote {_shown(target)}")
        report = compare_with_lqr(cfg, res.policy, cfg.ppo.eval_episodes)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_yaml_atomic(run_dir / "validation.yaml", report)
    print(f"PPO: {report['ppo']['summary']}\nLQR: {report['lqr']['summary']}")
    return 0


def _shown(path: Path) -> str:
    """``path`` relative to the repository when inside it (no machine paths in messages)."""
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)
