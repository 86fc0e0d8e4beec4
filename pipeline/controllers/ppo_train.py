"""The ``train`` stage: PPO (stable-baselines3) for the motor-force policy of paper §3.

The task is :mod:`pipeline.envs.quadrotor` (``cfg.ppo`` holds every setting). Training runs
``cfg.ppo.n_envs`` vehicles together in :class:`~pipeline.envs.vector.QuadrotorVecEnv`, logs
a learning curve, checkpoints, and every ``eval_every_timesteps`` flies the current policy's
deterministic mean action on ``eval_episodes`` seeded validation episodes (the paper's initial
distribution, seed ``eval_seed``, never used for training). It stops as soon as the paper's
criterion is met (``success_fraction`` of the episodes end with error norm ``<= success_norm``)
and exports that policy for :mod:`pipeline.controllers.ppo` (NumPy, no torch at fly time).

Policy structure (:class:`HoverPolicy`): SB3's ``MlpPolicy`` (separate tanh MLPs for actor and
critic, Gaussian actions with state-independent log-std) with one change: the actor's mean is
``W_out (h(o) - h(0))`` with no output bias, so that at zero error it commands exactly hover.
The network still learns every gain; the change only pins the known equilibrium, which a
float-precision bias would otherwise shift by more than the 0.01 criterion allows.

Outputs in the run directory (``runs/train/<name>/``): ``checkpoint.zip`` (resumable),
``history.csv`` and ``learning_curve.png``, ``policy.npz`` (the exported policy),
``validation.yaml`` (the final check with :func:`pipeline.dynamics.step`, PPO vs LQR) and
``config.yaml`` (the resolved configuration). The exported policy and a YAML of its training
settings go to ``--export`` (default ``cfg.controller.ppo_policy``).
"""

from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecMonitor
from torch import nn
from tqdm import tqdm

from pipeline.config import Config, config_to_dict
from pipeline.controllers.ppo import NumpyPolicy
from pipeline.controllers.validation import (
    ValidationResult,
    final_norms_batch,
    validate_controller,
    validation_initial_states,
)
from pipeline.envs.quadrotor import OBS_CLIP, TaskSpec
from pipeline.envs.vector import QuadrotorVecEnv
from pipeline.errors import OutputError
from pipeline.files.atomic import write_bytes_atomic, write_yaml_atomic
from pipeline.files.policy import policy_npz_bytes
from pipeline.files.provenance import provenance
from pipeline.geometry import FloatArray

log = logging.getLogger(__name__)

HISTORY_FIELDS = (
    "timesteps",
    "wall_s",
    "mean_return",
    "mean_length",
    "success_fraction",
    "median_norm",
)


class HoverMlpExtractor(MlpExtractor):
    """SB3's MLP extractor whose actor latent is ``h(o) - h(0)`` (zero at the set-point)."""

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features) - self.policy_net(torch.zeros_like(features[:1]))


class HoverPolicy(ActorCriticPolicy):
    """``MlpPolicy`` with :class:`HoverMlpExtractor` and a bias-free (frozen zero) action layer."""

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = HoverMlpExtractor(
            self.features_dim, net_arch=self.net_arch, activation_fn=self.activation_fn,
            device=self.device,
        )  # fmt: skip

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        assert isinstance(self.action_net, nn.Linear)
        with torch.no_grad():
            self.action_net.bias.zero_()
        self.action_net.bias.requires_grad_(False)  # Adam skips parameters without gradient


def export_policy(model: PPO, task: TaskSpec) -> NumpyPolicy:
    """The deterministic actor of ``model`` as a :class:`NumpyPolicy`."""
    pol = model.policy
    assert isinstance(pol.mlp_extractor, HoverMlpExtractor)
    linears = [m for m in pol.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    activations = [m for m in pol.mlp_extractor.policy_net if not isinstance(m, nn.Linear)]
    if not all(isinstance(m, nn.Tanh) for m in activations):
        raise TypeError("export supports tanh hidden layers only")

    def arr(t: torch.Tensor) -> FloatArray:
        return t.detach().cpu().numpy().astype(np.float64)

    c = task.vehicle.config
    assert isinstance(pol.action_net, nn.Linear)
    return NumpyPolicy(
        weights=tuple(arr(m.weight) for m in linears),
        biases=tuple(arr(m.bias) for m in linears),
        W_out=arr(pol.action_net.weight),
        obs_scale=task.obs_scale.copy(),
        obs_clip=OBS_CLIP,
        hover_force_N=task.vehicle.hover_force_N,
        motor_force_min_N=c.motor_force_min_N,
        motor_force_max_N=c.motor_force_max_N,
    )


def torch_mean_action(model: PPO, obs: FloatArray) -> FloatArray:
    """Deterministic action of ``model`` (torch forward, clipped to [-1, 1]) for ``obs`` (n, 12)."""
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(obs, dtype=torch.float32))
        mean = dist.distribution.mean.numpy()  # type: ignore[union-attr]
    return np.clip(mean.astype(np.float64), -1.0, 1.0)


def n_parameters(model: PPO) -> dict[str, int]:
    """Trainable parameter counts of the actor, the critic and the whole policy."""
    pol = model.policy
    count = lambda ps: sum(p.numel() for p in ps if p.requires_grad)  # noqa: E731
    actor = count(pol.mlp_extractor.policy_net.parameters()) + count(pol.action_net.parameters())
    critic = count(pol.mlp_extractor.value_net.parameters()) + count(pol.value_net.parameters())
    return {
        "actor": actor,
        "critic": critic,
        "log_std": int(pol.log_std.numel()),
        "total": count(pol.parameters()),
    }


def curriculum_fraction(cfg: Config, timesteps: int) -> float:
    """Fraction of the initial ranges used at ``timesteps``: linear ramp, then 1."""
    p = cfg.ppo
    if p.curriculum_timesteps <= 0 or timesteps >= p.curriculum_timesteps:
        return 1.0
    return p.curriculum_start + (1.0 - p.curriculum_start) * timesteps / p.curriculum_timesteps


@dataclass(frozen=True)
class LearningRateSchedule:
    """Adam step size against training progress, for SB3's ``learning_rate`` callable.

    Constant ``cfg.ppo.learning_rate`` until ``lr_decay_start`` timesteps, then log-linear down
    to ``learning_rate_final`` at ``lr_decay_end``, constant after. SB3 passes the remaining
    progress ``1 - t / total``, so the schedule knows the budget ``total_timesteps`` of the run
    (the same on a resume, which keeps the schedule continuous).
    """

    initial: float
    final: float
    start: int  # timesteps
    end: int  # timesteps
    total_timesteps: int

    @classmethod
    def from_config(cls, cfg: Config, total_timesteps: int) -> LearningRateSchedule:
        p = cfg.ppo
        return cls(p.learning_rate, p.learning_rate_final, p.lr_decay_start, p.lr_decay_end,
                   total_timesteps)  # fmt: skip

    def at(self, timesteps: float) -> float:
        """Learning rate after ``timesteps`` timesteps."""
        if self.end <= self.start or timesteps <= self.start:
            return self.initial
        f = min(1.0, (timesteps - self.start) / (self.end - self.start))
        return self.initial * (self.final / self.initial) ** f

    def __call__(self, progress_remaining: float) -> float:
        return self.at((1.0 - progress_remaining) * self.total_timesteps)


def policy_forces(policy: NumpyPolicy) -> Any:
    """Batched ``e (n, 12) -> u (n, 4) [N]`` of a NumPy policy (for :func:`final_norms_batch`)."""
    return lambda e: policy.forces(policy.action(policy.observation(e)))


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    timesteps: int
    wall_s: float  # training wall time, summed over resumed sessions [s]
    validation: ValidationResult | None  # last periodic validation (batched dynamics)
    criterion_met: bool
    policy: NumpyPolicy


class _TrainCallback(BaseCallback):
    """Progress bar, curriculum, learning curve, periodic validation, checkpoints, early stop."""

    def __init__(self, cfg: Config, task: TaskSpec, run_dir: Path, history: list[dict[str, float]],
                 wall_offset_s: float, total: int, progress: bool) -> None:  # fmt: skip
        super().__init__()
        self.cfg, self.task, self.run_dir, self.history = cfg, task, run_dir, history
        self.wall_offset_s, self.total, self.progress = wall_offset_s, total, progress
        self.x0 = validation_initial_states(cfg, cfg.ppo.eval_episodes)
        self.t_start = time.perf_counter()
        self.next_eval = 0
        self.best: tuple[float, NumpyPolicy] | None = None
        self.last: ValidationResult | None = None
        self.met = False
        self.pbar: Any = None

    def wall_s(self) -> float:
        return self.wall_offset_s + time.perf_counter() - self.t_start

    def _on_training_start(self) -> None:
        every = self.cfg.ppo.eval_every_timesteps
        self.next_eval = (self.num_timesteps // every + 1) * every
        self.pbar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", desc="train",
                         disable=not self.progress, smoothing=0.05)  # fmt: skip

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs)
        if self.num_timesteps < self.next_eval:
            return True
        self.next_eval += self.cfg.ppo.eval_every_timesteps
        return not self.evaluate()

    def _on_rollout_end(self) -> None:
        self.training_env.set_attr(
            "init_fraction", curriculum_fraction(self.cfg, self.num_timesteps)
        )
        eps = list(self.model.ep_info_buffer or [])
        if eps:
            self.record(
                float(np.mean([e["r"] for e in eps])), float(np.mean([e["l"] for e in eps]))
            )

    def record(
        self, mean_return: float, mean_length: float, val: ValidationResult | None = None
    ) -> None:
        row = {
            "timesteps": float(self.num_timesteps), "wall_s": self.wall_s(),
            "mean_return": mean_return, "mean_length": mean_length,
            "success_fraction": val.success_fraction if val else math.nan,
            "median_norm": float(np.median(val.final_norms)) if val else math.nan,
        }  # fmt: skip
        self.history.append(row)

    def evaluate(self) -> bool:
        """Validate the current policy; checkpoint; return True when the criterion is met."""
        policy = export_policy(self.model, self.task)  # type: ignore[arg-type]
        val = final_norms_batch(self.cfg, policy_forces(policy), self.x0)
        self.last = val
        eps = list(self.model.ep_info_buffer or [])
        mean_r = float(np.mean([e["r"] for e in eps])) if eps else math.nan
        mean_l = float(np.mean([e["l"] for e in eps])) if eps else math.nan
        self.record(mean_r, mean_l, val)
        score = val.success_fraction - 1e-3 * float(np.median(val.final_norms))
        if self.best is None or score > self.best[0]:
            self.best = (score, policy)
            write_bytes_atomic(self.run_dir / "policy.npz", policy_npz_bytes(policy))
        self.model.save(self.run_dir / "checkpoint.zip")
        write_history(self.run_dir / "history.csv", self.history)
        plot_history(self.run_dir / "learning_curve.png", self.history, self.cfg)
        line = f"{self.num_timesteps:>10d} steps {self.wall_s():7.0f} s  return {mean_r:6.1f}"
        tqdm.write(f"{line}  {val.summary()}")
        self.met = val.met
        return self.met

    def _on_training_end(self) -> None:
        if self.pbar is not None:
            self.pbar.close()


def write_history(path: Path, rows: list[dict[str, float]]) -> None:
    """Learning curve as CSV (one row per rollout; validation columns filled on eval rows)."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=HISTORY_FIELDS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def read_history(path: Path) -> list[dict[str, float]]:
    if not path.exists():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot_history(path: Path, rows: list[dict[str, float]], cfg: Config) -> None:
    """Learning curve PNG: mean episode return and validation success fraction vs timesteps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([r["timesteps"] for r in rows]) / 1e6
    ret = np.array([r["mean_return"] for r in rows])
    succ = np.array([r["success_fraction"] for r in rows])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(t, ret)
    a1.set_ylabel("mean episode return")
    a1.grid(alpha=0.3)
    ev = np.isfinite(succ)
    a2.plot(t[ev], 100 * succ[ev], "o-")
    a2.axhline(100 * cfg.ppo.success_fraction, color="k", ls="--", lw=0.8)
    a2.set_ylabel(f"validation: % with |e| <= {cfg.ppo.success_norm:g}")
    a2.set_xlabel("timesteps [millions]")
    a2.set_ylim(-2, 102)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def _make_env(cfg: Config, done: int) -> VecMonitor:
    """Training environment; seeded by ``ppo.seed + done`` (``done``: timesteps already trained)."""
    env = QuadrotorVecEnv(
        cfg, cfg.ppo.n_envs, seed=cfg.ppo.seed + done, init_fraction=curriculum_fraction(cfg, done)
    )
    return VecMonitor(env)


def make_model(cfg: Config, env: VecMonitor, lr: LearningRateSchedule | None = None) -> PPO:
    """A fresh PPO model of ``cfg.ppo`` on ``env`` (``lr``: default, over the config's budget)."""
    p = cfg.ppo
    lr = lr or LearningRateSchedule.from_config(cfg, p.total_timesteps)
    arch = list(p.net_arch)
    return PPO(
        HoverPolicy, env, learning_rate=lr, n_steps=p.n_steps, batch_size=p.batch_size,
        n_epochs=p.n_epochs, gamma=p.gamma, gae_lambda=p.gae_lambda, clip_range=p.clip_range,
        ent_coef=p.ent_coef, vf_coef=p.vf_coef, max_grad_norm=p.max_grad_norm, seed=p.seed,
        device="cpu", verbose=0,
        policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "activation_fn": nn.Tanh,
                       "log_std_init": p.log_std_init},
    )  # fmt: skip


def train(
    cfg: Config, run_dir: Path, *, resume: bool = False, force: bool = False,
    total_timesteps: int | None = None, progress: bool = True,
) -> TrainResult:  # fmt: skip
    """Train (or resume) PPO until the criterion is met or the timestep budget is spent.

    Parameters
    ----------
    cfg : Config
        Resolved configuration; ``cfg.ppo`` holds the training settings.
    run_dir : Path
        Output directory (see the module docstring).
    resume : bool
        Continue from ``run_dir/checkpoint.zip`` (its timesteps count towards the budget).
    force : bool
        Start from scratch even if ``run_dir`` holds a previous run (it is overwritten).
    total_timesteps : int, optional
        Overrides ``cfg.ppo.total_timesteps``.

    Raises
    ------
    OutputError
        ``run_dir`` holds a previous run and neither ``resume`` nor ``force`` is given, or it
        cannot be written.
    """
    run_dir = Path(run_dir)
    ckpt = run_dir / "checkpoint.zip"
    if ckpt.exists() and not (resume or force):
        raise OutputError(f"{run_dir}: holds a training run (use --resume or --force)")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{run_dir}: cannot create run directory: {e.strerror}") from None
    total = cfg.ppo.total_timesteps if total_timesteps is None else total_timesteps
    torch.set_num_threads(cfg.ppo.torch_threads)
    task = TaskSpec.from_config(cfg)
    lr = LearningRateSchedule.from_config(cfg, total)
    history: list[dict[str, float]] = []
    wall_offset = 0.0
    if resume and ckpt.exists():
        history = read_history(run_dir / "history.csv")
        wall_offset = history[-1]["wall_s"] if history else 0.0
        # Today's schedule (the pickled one may predate a config change).
        schedule = {"learning_rate": lr, "lr_schedule": lr}
        model = PPO.load(ckpt, device="cpu", custom_objects=schedule)
        done = model.num_timesteps
        venv = _make_env(cfg, done)
        model.set_env(venv)
        log.info("resuming %s at %d timesteps", ckpt, done)
    else:
        done = 0
        venv = _make_env(cfg, 0)
        model = make_model(cfg, venv, lr)
    write_yaml_atomic(
        run_dir / "config.yaml", {"provenance": provenance(), "config": config_to_dict(cfg)}
    )
    cb = _TrainCallback(cfg, task, run_dir, history, wall_offset, total, progress)
    # our own history.csv is the log: SB3's default logger would leave an empty SB3-<date>
    # folder in the system temp directory on every learn()
    model.set_logger(Logger(folder=None, output_formats=[]))
    if done < total:
        model.learn(total_timesteps=total - done, callback=cb, reset_num_timesteps=not resume)
    if not cb.met:  # budget spent without an early stop: validate the final policy too
        if getattr(cb, "model", None) is None:  # nothing left to learn on a resumed run
            cb.init_callback(model)
        cb.evaluate()
    assert cb.best is not None
    return TrainResult(run_dir, model.num_timesteps, cb.wall_s(), cb.last, cb.met, cb.best[1])


def export(result: TrainResult, cfg: Config, path: Path) -> None:
    """Write the trained policy to ``path`` and its training record to ``path`` with ``.yaml``."""
    write_bytes_atomic(path, policy_npz_bytes(result.policy))
    record = {
        "policy": path.name,
        "criterion_met": result.criterion_met,
        "timesteps": result.timesteps,
        "train_wall_s": round(result.wall_s, 1),
        "actor_parameters": result.policy.n_parameters,
        "validation": result.validation.summary() if result.validation else None,
        "provenance": provenance(),
        "train_config": {"ppo": config_to_dict(cfg)["ppo"], "sim": config_to_dict(cfg)["sim"]},
    }
    write_yaml_atomic(path.with_suffix(".yaml"), record)


def compare_with_lqr(
    cfg: Config, policy: NumpyPolicy, n: int, progress: bool = True
) -> dict[str, Any]:
    """Fly the policy and the LQR on the same ``n`` seeded episodes (reference dynamics)."""
    from pipeline.controllers.classical import LqrController
    from pipeline.controllers.ppo import PolicyController
    from pipeline.dynamics import make_vehicle

    x0 = validation_initial_states(cfg, n)
    out: dict[str, Any] = {
        "episodes": n,
        "eval_seed": cfg.ppo.eval_seed,
        "success_norm": cfg.ppo.success_norm,
    }
    lqr = LqrController.design(make_vehicle(cfg.vehicle), cfg.controller.lqr, cfg.sim.dt_s)
    for name, ctrl in (("ppo", PolicyController(policy)), ("lqr", lqr)):
        res = validate_controller(cfg, ctrl, x0, progress=progress)
        out[name] = {
            "summary": res.summary(),
            "successes": res.successes,
            "success_fraction": res.success_fraction,
            "criterion_met": res.met,
            "failures": {i: float(res.final_norms[i]) for i in res.failures},
            "median_final_norm": float(np.median(res.final_norms)),
        }
    return out
