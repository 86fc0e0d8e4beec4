"""The PPO policy: NumPy vs torch forward, the committed policy's criterion, bad files, training."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.cli import main as cli_main
from pipeline.config import REPO_ROOT, load_config
from pipeline.controllers import make_controller
from pipeline.controllers.ppo import FORMAT_VERSION, NumpyPolicy
from pipeline.controllers.validation import validate_controller, validation_initial_states
from pipeline.dynamics import make_vehicle
from pipeline.errors import PolicyError
from pipeline.files.atomic import write_bytes_atomic
from pipeline.files.policy import flight_policy, policy_npz_bytes, policy_path, read_policy


@pytest.fixture(scope="module")
def model_and_task(cfg):
    """A fresh (untrained, weights perturbed away from the small init) SB3 model."""
    import torch

    from pipeline.controllers.ppo_train import _make_env, make_model
    from pipeline.envs.quadrotor import TaskSpec

    small = load_config(overrides={"ppo": {"n_envs": 4, "n_steps": 8, "batch_size": 32}})
    model = make_model(small, _make_env(small, 0))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in model.policy.parameters():
            if p.requires_grad:
                p.add_(0.05 * torch.randn(p.shape, generator=g))
    return model, TaskSpec.from_config(small)


def test_numpy_forward_matches_torch(model_and_task):
    from pipeline.controllers.ppo_train import export_policy, torch_mean_action

    model, task = model_and_task
    policy = export_policy(model, task)
    obs = np.random.default_rng(0).uniform(-2.0, 2.0, (500, 12)).astype(np.float32)
    a_np = policy.action(obs.astype(np.float64))
    assert np.mean(np.abs(a_np) < 1.0) > 0.5  # mostly unsaturated: not a trivial comparison
    # The same torch modules in float64: the NumPy pass must reproduce them to rounding.
    np.testing.assert_allclose(a_np, _torch_float64_action(model, obs), atol=1e-12, rtol=0)
    # SB3's own float32 path (what training runs): float32 rounding only. Typically 4e-7; one
    # run on this 2-core machine saw 3e-5 (not isolated), hence the looser bound here.
    np.testing.assert_allclose(a_np, torch_mean_action(model, obs), atol=1e-4, rtol=0)


def _torch_float64_action(model, obs: np.ndarray) -> np.ndarray:
    """The deterministic actor of ``model`` run by torch in float64 (a copy), clipped to [-1, 1]."""
    import copy

    import torch

    pol = copy.deepcopy(model.policy).double()
    with torch.no_grad():
        latent = pol.mlp_extractor.forward_actor(torch.as_tensor(obs, dtype=torch.float64))
        mean = pol.action_net(latent).numpy()
    return np.clip(mean, -1.0, 1.0)


def test_policy_commands_exact_hover_at_set_point(model_and_task):
    """Structural: zero error -> a = 0 -> every motor at m g / 4 (torch and NumPy)."""
    from pipeline.controllers.ppo_train import export_policy, torch_mean_action

    model, task = model_and_task
    policy = export_policy(model, task)
    zero = np.zeros((1, 12))
    assert np.all(torch_mean_action(model, zero.astype(np.float32)) == 0.0)
    np.testing.assert_array_equal(policy.forces(policy.action(zero)), task.vehicle.hover_force_N)


def test_saved_policy_round_trips(model_and_task, tmp_path):
    from pipeline.controllers.ppo_train import export_policy

    model, task = model_and_task
    policy = export_policy(model, task)
    write_bytes_atomic(tmp_path / "p.npz", policy_npz_bytes(policy))
    back = read_policy(tmp_path / "p.npz")
    obs = np.random.default_rng(1).uniform(-1, 1, (20, 12))
    np.testing.assert_allclose(back.action(obs), policy.action(obs), atol=1e-6)
    assert back.n_parameters == policy.n_parameters


def test_flying_needs_no_torch():
    code = (
        "import sys; from pipeline.config import load_config; "
        "from pipeline.controllers import make_controller; "
        "from pipeline.dynamics import make_vehicle; "
        "from pipeline.files.policy import flight_policy; "
        "cfg = load_config(overrides={'controller': {'kind': 'ppo'}}); "
        "c = make_controller(cfg.controller, make_vehicle(cfg.vehicle), cfg.sim.dt_s, "
        "flight_policy(cfg.controller)); "
        "assert 'torch' not in sys.modules and 'gymnasium' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO_ROOT)


@pytest.mark.slow
def test_committed_policy_meets_criterion_on_20_episodes(cfg):
    """The committed policy, flown with pipeline.dynamics.step: >= 95% of 20 seeded episodes
    end with error norm <= 0.01 after 10 s (the paper's criterion, first 20 validation episodes)."""
    vehicle = make_vehicle(cfg.vehicle)
    ctrl = make_controller(cfg.controller, vehicle, cfg.sim.dt_s, flight_policy(cfg.controller))
    res = validate_controller(cfg, ctrl, validation_initial_states(cfg, 20))
    assert res.success_fraction >= cfg.ppo.success_fraction, res.summary()


def test_committed_policy_holds_hover_exactly(cfg):
    from pipeline.dynamics import State, step

    vehicle = make_vehicle(cfg.vehicle)
    ctrl = make_controller(cfg.controller, vehicle, cfg.sim.dt_s, flight_policy(cfg.controller))
    sp = np.array([0.0, 0.0, cfg.sim.altitude_m])
    s = State(sp.copy(), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_array_equal(ctrl(s, sp), vehicle.hover_force_N)
    s1 = step(vehicle, s, ctrl(s, sp), cfg.sim.dt_s, cfg.sim.dynamics_substeps)
    assert np.abs(s1.p_W - sp).max() < 1e-12


def test_committed_policy_has_training_record(cfg):
    path = policy_path(cfg.controller)
    record = yaml.safe_load(path.with_suffix(".yaml").read_text())
    assert record["criterion_met"] is True
    assert record["train_config"]["ppo"]["net_arch"] == list(cfg.ppo.net_arch)
    assert path.stat().st_size < 200_000


def _write(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, **arrays)
    return path


def _good_arrays(cfg) -> dict[str, np.ndarray]:
    with np.load(policy_path(cfg.controller)) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize(
    "name, mutate, message",
    [
        ("version", lambda a: a.update(format_version=np.array(FORMAT_VERSION + 1)), "version"),
        ("key", lambda a: a.pop("W_out"), "W_out"),
        ("shape", lambda a: a.update(W_out=np.zeros((3, a["W_out"].shape[1]))), "output layer"),
        ("layer", lambda a: a.update(W0=np.zeros((a["W0"].shape[0], 11))), "layer 0"),
        ("nan", lambda a: a.update(b0=np.full_like(a["b0"], np.nan)), "not finite"),
        ("vehicle", lambda a: a.update(hover_force_N=np.array(3.0)), "trained for"),
    ],
)
def test_incompatible_policy_file_raises(cfg, tmp_path, name, mutate, message):
    arrays = _good_arrays(cfg)
    mutate(arrays)
    path = _write(tmp_path / f"{name}.npz", **arrays)
    bad = load_config(overrides={"controller": {"kind": "ppo", "ppo_policy": str(path)}})
    with pytest.raises(PolicyError, match=message) as info:
        policy = flight_policy(bad.controller)
        make_controller(bad.controller, make_vehicle(bad.vehicle), bad.sim.dt_s, policy)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_missing_and_corrupt_policy_files(tmp_path):
    with pytest.raises(PolicyError, match="not found"):
        read_policy(tmp_path / "absent.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip archive")
    with pytest.raises(PolicyError, match="junk.npz"):
        read_policy(junk)


def test_cli_exit_code_2_on_bad_policy(tmp_path, capsys):
    missing = tmp_path / "missing.npz"
    user = tmp_path / "ppo.yaml"
    user.write_text(yaml.safe_dump({"controller": {"kind": "ppo", "ppo_policy": str(missing)}}))
    run = tmp_path / "run"
    code = cli_main(["simulate", "--traj", "hover", "--run", str(run), "--config", str(user)])
    err = capsys.readouterr().err
    assert code == 2 and "missing.npz" in err and len(err.strip().splitlines()) == 1
    assert not run.exists()
    code = cli_main(["train", "--validate-only", "--policy", str(missing), "--run", str(run)])
    assert code == 2 and "missing.npz" in capsys.readouterr().err


def test_numpy_policy_is_small_and_fast(cfg):
    policy = read_policy(policy_path(cfg.controller))
    assert isinstance(policy, NumpyPolicy)
    assert 5_000 < policy.n_parameters < 30_000


def test_learning_rate_schedule_is_log_linear_between_its_timesteps():
    from pipeline.controllers.ppo_train import LearningRateSchedule

    s = LearningRateSchedule(3e-4, 3e-5, start=4_000_000, end=12_000_000, total_timesteps=4 * 10**7)
    assert s.at(0) == s.at(4_000_000) == 3e-4
    assert s.at(8_000_000) == pytest.approx(np.sqrt(3e-4 * 3e-5), rel=1e-12)  # geometric mean
    assert s.at(12_000_000) == pytest.approx(3e-5) and s.at(39_000_000) == pytest.approx(3e-5)
    assert s(1.0 - 8_000_000 / 4e7) == pytest.approx(s.at(8_000_000))  # SB3's progress
    flat = LearningRateSchedule(3e-4, 3e-5, start=5, end=5, total_timesteps=10)
    assert flat(0.0) == flat(1.0) == 3e-4


@pytest.mark.slow
@pytest.mark.train
def test_short_training_raises_mean_return(tmp_path, monkeypatch):
    """50k timesteps (half a minute): the mean episode return goes up (2.5 → 5.7 on 2026-12-19,
    against the 1.3 × asked); resume continues;
    nothing is left in the system temp directory (SB3's default logger makes a folder there)."""
    from pipeline.controllers.ppo_train import read_history, train

    temp = tmp_path / "system-temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))

    small = load_config(
        overrides={
            "ppo": {"total_timesteps": 50_000, "n_envs": 64, "n_steps": 128, "batch_size": 2048,
                    "eval_every_timesteps": 25_000, "eval_episodes": 20, "curriculum_timesteps": 0,
                    "learning_rate_final": 1e-4, "lr_decay_start": 10_000, "lr_decay_end": 45_000},
        }
    )  # fmt: skip
    res = train(small, tmp_path / "run", progress=False)
    rows = [
        r for r in read_history(tmp_path / "run" / "history.csv") if np.isfinite(r["mean_return"])
    ]
    assert res.timesteps >= 50_000
    assert rows[-1]["mean_return"] > 1.3 * rows[0]["mean_return"]
    assert (tmp_path / "run" / "learning_curve.png").stat().st_size > 1000
    assert (tmp_path / "run" / "checkpoint.zip").exists()
    from stable_baselines3 import PPO

    # The optimiser ran the decayed step size at the end (the schedule is wired into SB3).
    lr_end = PPO.load(tmp_path / "run" / "checkpoint.zip").policy.optimizer.param_groups[0]["lr"]
    assert lr_end == pytest.approx(1e-4)
    # Resuming continues the count instead of starting over.
    more = load_config(overrides={"ppo": {**small.ppo.__dict__, "total_timesteps": 60_000}})
    res2 = train(more, tmp_path / "run", resume=True, progress=False)
    assert res2.timesteps > res.timesteps
    assert not list(temp.glob("SB3-*"))


def test_export_policy_is_explicit_and_says_what_it_replaces(cfg, tmp_path, capsys):
    """export-policy copies a checked policy into place and names what it replaced."""
    source = tmp_path / "train" / "policy.npz"
    source.parent.mkdir()
    shutil.copy(policy_path(cfg.controller), source)
    (source.with_suffix(".yaml")).write_text("validation: 198/200 test record\n")
    target = tmp_path / "pkg" / "ppo_policy.npz"
    assert cli_main(["export-policy", "--from", str(source), "--to", str(target)]) == 0
    out = capsys.readouterr().out
    assert "replaced" in out and "sha256 none" in out and "198/200 test record" in out
    assert target.read_bytes() == source.read_bytes()
    assert target.with_suffix(".yaml").read_text() == source.with_suffix(".yaml").read_text()
    assert cli_main(["export-policy", "--from", str(source), "--to", str(target)]) == 0
    assert "sha256 none" not in capsys.readouterr().out  # now it replaces a real file
    heavier = tmp_path / "heavy.yaml"
    heavier.write_text("vehicle: {mass_kg: 1.2}\n")  # another hover force: not this policy's
    before = target.read_bytes()
    code = cli_main(["export-policy", "--from", str(source), "--to", str(target),
                     "--config", str(heavier)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and "hover/min/max forces" in err and "\n" not in err
    assert target.read_bytes() == before
