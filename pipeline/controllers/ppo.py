"""The trained PPO policy as a controller: a pure-NumPy forward pass of exported weights.

Flying the policy needs no torch: ``pipeline/controllers/ppo_train.py`` exports the actor of the
stable-baselines3 model (the deterministic mean action) into a small ``.npz`` file, read and
written by :mod:`pipeline.files.policy`; this module holds its arrays' format and checks.

Policy file (``FORMAT_VERSION`` 1), arrays:

- ``format_version`` (), ``obs_scale`` (12,), ``obs_clip`` (): observation = clip(e / obs_scale)
  of the error state ``e`` of :func:`pipeline.controllers.error_state`;
- ``W0, b0, ..., W{L-1}, b{L-1}``: the hidden tanh layers (``W_k`` of shape (out, in));
- ``W_out`` (4, H): the mean action is ``W_out (h(o) - h(0))`` with ``h`` the last hidden
  activation; subtracting its value at the set-point is part of the trained network (see
  ``HoverPolicy`` in ``ppo_train.py``): the policy outputs exactly hover at zero error;
- ``hover_force_N``, ``motor_force_min_N``, ``motor_force_max_N`` (): the vehicle it was
  trained for.

The action ``a`` (4,), clipped to [-1, 1], maps to motor forces
``u = u_hover + a (u_max - u_hover)`` clipped to the motor range (as
:func:`pipeline.envs.quadrotor.action_to_forces`, repeated here in NumPy so that flying imports
neither torch nor gymnasium).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from pipeline.controllers import error_state
from pipeline.dynamics import State, Vehicle
from pipeline.errors import PolicyError
from pipeline.geometry import FloatArray

FORMAT_VERSION = 1
N_OBS = 12
N_ACT = 4


@dataclass(frozen=True)
class NumpyPolicy:
    """Weights of the exported actor (float64 copies of the trained float32 weights)."""

    weights: tuple[FloatArray, ...]  # W0, W1, ... hidden layers, (out, in)
    biases: tuple[FloatArray, ...]
    W_out: FloatArray  # (4, H)
    obs_scale: FloatArray  # (12,)
    obs_clip: float
    hover_force_N: float
    motor_force_min_N: float
    motor_force_max_N: float

    @property
    def n_parameters(self) -> int:
        """Trainable parameters of the actor (the output layer has no bias)."""
        return sum(w.size + b.size for w, b in zip(self.weights, self.biases)) + self.W_out.size

    @cached_property
    def h_zero(self) -> FloatArray:
        """Last hidden activation at zero observation (H,), in float64."""
        return self._hidden(np.zeros(N_OBS))

    def _hidden(self, obs: FloatArray) -> FloatArray:
        # einsum, not ``@``: these products are tiny, and a multi-threaded BLAS makes them
        # 100x slower on a loaded machine (measured: 2 ms instead of 20 us per layer).
        h = obs
        for W, b in zip(self.weights, self.biases):
            h = np.tanh(np.einsum("...j,ij->...i", h, W) + b)
        return h

    def observation(self, e: FloatArray) -> FloatArray:
        """Observation of error state(s) ``e`` (..., 12)."""
        return np.clip(e / self.obs_scale, -self.obs_clip, self.obs_clip)

    def action(self, obs: FloatArray) -> FloatArray:
        """Deterministic normalised action(s) in [-1, 1] of observation(s) ``obs`` (..., 12)."""
        a = np.einsum("...j,ij->...i", self._hidden(obs) - self.h_zero, self.W_out)
        return np.clip(a, -1.0, 1.0)

    def forces(self, a: FloatArray) -> FloatArray:
        """Motor forces [N] of normalised action(s) ``a``."""
        u = self.hover_force_N + a * (self.motor_force_max_N - self.hover_force_N)
        return np.clip(u, self.motor_force_min_N, self.motor_force_max_N)

    def to_arrays(self) -> dict[str, FloatArray]:
        """The policy file's arrays (format above), weights as float32."""
        arrays: dict[str, FloatArray] = {
            "format_version": np.array(FORMAT_VERSION), "obs_scale": self.obs_scale,
            "obs_clip": np.array(self.obs_clip), "W_out": self.W_out.astype(np.float32),
            "hover_force_N": np.array(self.hover_force_N),
            "motor_force_min_N": np.array(self.motor_force_min_N),
            "motor_force_max_N": np.array(self.motor_force_max_N),
        }  # fmt: skip
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"W{k}"], arrays[f"b{k}"] = W.astype(np.float32), b.astype(np.float32)
        return arrays


def policy_from_arrays(data: Mapping[str, FloatArray], where: str) -> NumpyPolicy:
    """The policy of a policy file's arrays ``data``, checked (``where``: the file, for errors).

    Raises
    ------
    PolicyError
        Wrong format version, missing keys or inconsistent shapes; the message names ``where``.
    """
    try:
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise PolicyError(
                f"{where}: policy format version {version}, expected {FORMAT_VERSION}"
            )
        n_hidden = sum(1 for k in data if k.startswith("W") and k[1:].isdigit())
        weights = tuple(data[f"W{k}"].astype(np.float64) for k in range(n_hidden))
        biases = tuple(data[f"b{k}"].astype(np.float64) for k in range(n_hidden))
        policy = NumpyPolicy(
            weights=weights,
            biases=biases,
            W_out=data["W_out"].astype(np.float64),
            obs_scale=data["obs_scale"].astype(np.float64),
            obs_clip=float(data["obs_clip"]),
            hover_force_N=float(data["hover_force_N"]),
            motor_force_min_N=float(data["motor_force_min_N"]),
            motor_force_max_N=float(data["motor_force_max_N"]),
        )
    except KeyError as e:
        raise PolicyError(f"{where}: policy file lacks array {e.args[0]!r}") from None
    except (TypeError, ValueError) as e:
        raise PolicyError(f"{where}: malformed policy array ({e})") from None
    _check_shapes(where, policy)
    return policy


def _check_shapes(path: str, p: NumpyPolicy) -> None:
    if not p.weights:
        raise PolicyError(f"{path}: policy has no hidden layer")
    n_in = N_OBS
    for k, (W, b) in enumerate(zip(p.weights, p.biases)):
        if W.ndim != 2 or W.shape[1] != n_in or b.shape != (W.shape[0],):
            raise PolicyError(f"{path}: layer {k} has shapes {W.shape}, {b.shape}; input {n_in}")
        n_in = W.shape[0]
    if p.W_out.shape != (N_ACT, n_in):
        raise PolicyError(f"{path}: output layer {p.W_out.shape}, expected {(N_ACT, n_in)}")
    if p.obs_scale.shape != (N_OBS,) or not np.all(p.obs_scale > 0):
        raise PolicyError(f"{path}: obs_scale must be 12 positive numbers")
    finite = [np.isfinite(a).all() for a in (*p.weights, *p.biases, p.W_out)]
    if not all(finite):
        raise PolicyError(f"{path}: policy weights are not finite")


@dataclass(frozen=True)
class PolicyController:
    """The :class:`~pipeline.controllers.Controller` flying a :class:`NumpyPolicy`."""

    policy: NumpyPolicy

    def __call__(self, state: State, p_ref_W: FloatArray) -> FloatArray:
        p = self.policy
        return p.forces(p.action(p.observation(error_state(state, p_ref_W))))


def policy_controller(policy: NumpyPolicy, vehicle: Vehicle, where: str) -> PolicyController:
    """The controller flying ``policy`` on ``vehicle`` (PolicyError unless it was trained for
    ``vehicle``'s hover and motor forces; ``where``: the policy file, for the message)."""
    check_policy_vehicle(where, policy, vehicle)
    return PolicyController(policy)


def check_policy_vehicle(path: str | Path, policy: NumpyPolicy, vehicle: Vehicle) -> None:
    """PolicyError unless ``policy`` was trained for ``vehicle``'s hover and motor forces."""
    c = vehicle.config
    trained = (policy.hover_force_N, policy.motor_force_min_N, policy.motor_force_max_N)
    here = (vehicle.hover_force_N, c.motor_force_min_N, c.motor_force_max_N)
    if not np.allclose(trained, here, rtol=1e-9, atol=1e-12):
        raise PolicyError(
            f"{path}: policy trained for hover/min/max forces {trained} N, vehicle has {here} N"
        )
