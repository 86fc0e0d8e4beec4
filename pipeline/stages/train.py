"""The ``train`` stage: ``python -m pipeline train`` (a thin shell over the RL layer).

``python -m pipeline train [--run DIR] [--config FILE] [--seed N] [--timesteps N]
[--resume | --force] [--validate-only [--policy FILE]]``

The work is :func:`pipeline.controllers.ppo_train.train` (imported on use, so that other stages
do not load torch). Training writes only under its run directory (default
``runs/train/ppo-seed<SEED>``): checkpoints, history, ``policy.npz`` with its record
``policy.yaml``, and ``validation.yaml`` (the policy and the LQR flown on the same seeded
validation episodes with :func:`pipeline.dynamics.step`). Putting a policy into the package is
the separate ``export-policy`` stage. ``--validate-only`` flies an existing policy file
(default: the configured ``controller.ppo_policy``) against the LQR.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.errors import UserError
from pipeline.files.atomic import write_yaml_atomic
from pipeline.files.policy import policy_path
from pipeline.files.runconfig import resolve_config


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", type=Path, help="run directory (default runs/train/ppo-seed<SEED>)")
    p.add_argument("--config", type=Path, help="YAML file overlaying configs/default.yaml")
    p.add_argument("--seed", type=int, help="training seed (overrides ppo.seed)")
    p.add_argument("--timesteps", type=int, help="timestep budget (overrides ppo.total_timesteps)")
    p.add_argument("--resume", action="store_true", help="continue from the run's checkpoint")
    p.add_argument("--force", action="store_true", help="start afresh over an existing run")
    p.add_argument(
        "--validate-only", action="store_true", help="only fly a policy file and the LQR"
    )
    p.add_argument(
        "--policy",
        type=Path,
        help="policy file for --validate-only (default controller.ppo_policy)",
    )


def run_cli(args: argparse.Namespace) -> int:
    overrides: dict[str, dict[str, int]] = {"ppo": {}}  # empty: no command-line layer
    if args.seed is not None:
        overrides["ppo"]["seed"] = args.seed
    if args.timesteps is not None:
        overrides["ppo"]["total_timesteps"] = args.timesteps
    cfg = resolve_config(config_file=args.config, overrides=overrides).cfg
    from pipeline.controllers.ppo_train import compare_with_lqr, export, train

    run_dir = args.run or Path("runs/train") / f"ppo-seed{cfg.ppo.seed}"
    if args.validate_only:
        from pipeline.files.policy import read_policy

        report = compare_with_lqr(cfg, read_policy(args.policy or policy_path(cfg.controller)),
                                  cfg.ppo.eval_episodes)  # fmt: skip
    else:
        if args.policy is not None:
            raise UserError("--policy goes with --validate-only")
        res = train(cfg, run_dir, resume=args.resume, force=args.force)
        print(
            f"{run_dir}: {res.timesteps} timesteps in {res.wall_s:.0f} s; "
            f"criterion met: {res.criterion_met}"
        )
        export(res, cfg, run_dir / "policy.npz")
        print(f"wrote {run_dir / 'policy.npz'} (put it in the package with `make export-policy`)")
        report = compare_with_lqr(cfg, res.policy, cfg.ppo.eval_episodes)
    write_yaml_atomic(run_dir / "validation.yaml", report)
    print(f"PPO: {report['ppo']['summary']}\nLQR: {report['lqr']['summary']}")
    return 0
