"""Wind: a mean vector plus Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797, low altitude), pure.

Turbulence model
----------------
The low-altitude (h < 1000 ft) Dryden forms, with the altitude ``h`` in feet (below 10 ft the
forms are taken at 10 ft) and ``W20`` the wind speed at 20 ft of the intensity class
(``light`` 15 kt, ``moderate`` 30 kt, ``severe`` 45 kt; MIL-F-8785C §3.7.2.3), or, with
``mean_wind``, the configured mean wind carried to 20 ft by the standard's logarithmic profile
``W(h) = W20 ln(h / z0) / ln(20 / z0)`` (z0 = 0.15 ft), which ties the intensity to the wind
actually blowing (at 3 m, a 2.2 m/s mean gives σ_u = 0.51 m/s, σ_w = 0.26 m/s):

    σ_w = 0.1 W20,       σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2        [ft]

and the one-sided power spectral densities over the angular frequency ω [rad/s], with the
turbulence frozen in the air and advected past the vehicle at the airspeed V (Taylor):

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²      (same for w)

each integrating to σ² over ω ∈ [0, ∞). They are the outputs of the shaping filters
``H_u(s) = 1 / (1 + T_u s)`` and ``H_v(s) = (1 + √3 T_v s) / (1 + T_v s)²`` (``T = L / V``)
driven by white noise; :func:`turbulence_series` samples them exactly at the step Δt (Van Loan's
discretisation of the filter states, started from their stationary distribution), so the series
has the Dryden spectrum up to aliasing near the Nyquist frequency.

Axes: u along the mean wind's horizontal direction (x_W when there is none), v horizontal to its
left, w up. A hovering vehicle's airspeed is the mean wind speed; ``min_airspeed_m_s`` floors it
(the forms need V > 0). The vehicle's own motion does not change the advection speed (a
hover-scale simplification).

The wind acts on the vehicle through the translational drag of :mod:`pipeline.dynamics`, which
takes the velocity relative to the air.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov

from pipeline.config import WindConfig
from pipeline.geometry import FloatArray

FT = 0.3048  # [m]
KNOT = 0.514444  # [m/s]
#: W20 (wind speed at 20 ft) of each intensity class [m/s], MIL-F-8785C
W20_M_S = {"none": 0.0, "light": 15 * KNOT, "moderate": 30 * KNOT, "severe": 45 * KNOT}


@dataclass(frozen=True)
class DrydenParameters:
    """Intensities and scale lengths of the three components (u, v, w) at one altitude."""

    sigma_m_s: FloatArray  # (3,) σ_u, σ_v, σ_w [m/s]
    length_m: FloatArray  # (3,) L_u, L_v, L_w [m]
    airspeed_m_s: float  # V [m/s]


Z0_FT = 0.15  # surface roughness of the standard's wind profile [ft]


def w20_from_wind(speed_m_s: float, altitude_m: float) -> float:
    """W20 [m/s] of a mean wind ``speed_m_s`` blowing at ``altitude_m`` (logarithmic profile)."""
    h = max(altitude_m / FT, 10.0)
    return speed_m_s * math.log(20.0 / Z0_FT) / math.log(h / Z0_FT)


def dryden_parameters(
    turbulence: str, altitude_m: float, airspeed_m_s: float, w20_m_s: float | None = None
) -> DrydenParameters:
    """Low-altitude Dryden σ and L (module docstring) for an intensity class and altitude.

    ``w20_m_s``: the wind at 20 ft for ``turbulence: mean_wind`` (:func:`w20_from_wind`).
    """
    h = max(altitude_m / FT, 10.0)
    k = 0.177 + 0.000823 * h
    w20 = w20_m_s if turbulence == "mean_wind" else W20_M_S[turbulence]
    if w20 is None:
        raise ValueError("turbulence mean_wind needs w20_m_s")
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k**0.4
    L_uv = h / k**1.2 * FT
    return DrydenParameters(
        np.array([sigma_uv, sigma_uv, sigma_w]), np.array([L_uv, L_uv, h * FT]), airspeed_m_s
    )


def dryden_psd(component: int, f_hz: FloatArray, p: DrydenParameters) -> FloatArray:
    """One-sided PSD of component 0 (u), 1 (v) or 2 (w) over frequency ``f_hz`` [m²/s² / Hz]."""
    s, L, V = p.sigma_m_s[component], p.length_m[component], p.airspeed_m_s
    x = L * 2 * np.pi * np.asarray(f_hz, float) / V
    if component == 0:
        phi_w = s**2 * 2 * L / (np.pi * V) / (1 + x**2)
    else:
        phi_w = s**2 * L / (np.pi * V) * (1 + 3 * x**2) / (1 + x**2) ** 2
    return 2 * np.pi * phi_w  # per Hz: Φ_f(f) = 2π Φ_ω(2π f)


def _shaping_filter(component: int, T: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of the component's unit-gain shaping filter with time constant ``T`` [s]."""
    if component == 0:
        return np.array([[-1.0 / T]]), np.array([[1.0]]), np.array([[1.0 / T]])
    A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
    return A, np.array([[0.0], [1.0]]), np.array([[1.0 / T**2, math.sqrt(3.0) / T]])


def turbulence_series(
    p: DrydenParameters, n: int, dt_s: float, rng: np.random.Generator
) -> FloatArray:
    """Dryden turbulence (n, 3) in the (u, v, w) axes, sampled every ``dt_s`` [m/s].

    Each component's filter state is discretised exactly (``Φ = e^{AΔt}``, ``Q_d`` by Van Loan)
    and started from its stationary covariance; the output is scaled to the component's σ.
    """
    out = np.zeros((n, 3))
    for c in range(3):
        if p.sigma_m_s[c] == 0.0:
            continue
        A, B, C = _shaping_filter(c, p.length_m[c] / p.airspeed_m_s)
        m = len(A)
        M = np.zeros((2 * m, 2 * m))
        M[:m, :m] = -A
        M[:m, m:] = B @ B.T
        M[m:, m:] = A.T
        E = expm(M * dt_s)
        Phi = E[m:, m:].T
        Qd = Phi @ E[:m, m:]
        Qd = 0.5 * (Qd + Qd.T)
        P_inf = solve_discrete_lyapunov(Phi, Qd)
        gain = p.sigma_m_s[c] / math.sqrt(float((C @ P_inf @ C.T)[0, 0]))
        Lq = np.linalg.cholesky(Qd)
        noise = rng.standard_normal((n, m)) @ Lq.T
        x = np.linalg.cholesky(P_inf) @ rng.standard_normal(m)
        states = np.empty((n, m))
        for k in range(n):  # x_{k+1} = Φ x_k + w_k
            states[k] = x
            x = Phi @ x + noise[k]
        out[:, c] = gain * (states @ C[0])
    return out


def wind_series(
    cfg: WindConfig, altitude_m: float, n: int, dt_s: float, rng: np.random.Generator
) -> FloatArray:
    """Wind velocity in W (n, 3) [m/s]: the mean plus the turbulence rotated from (u, v, w)."""
    mean = np.asarray(cfg.mean_W_m_s, float)
    wind = np.tile(mean, (n, 1))
    if cfg.turbulence == "none":
        return wind
    speed_h = float(np.hypot(mean[0], mean[1]))
    V = max(float(np.linalg.norm(mean)), cfg.min_airspeed_m_s)
    heading = math.atan2(mean[1], mean[0]) if speed_h > 0 else 0.0
    c, s = math.cos(heading), math.sin(heading)
    R_W_uvw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    w20 = w20_from_wind(float(np.linalg.norm(mean)), altitude_m)
    p = dryden_parameters(cfg.turbulence, altitude_m, V, w20)
    turb = turbulence_series(p, n, dt_s, rng)
    return wind + turb @ R_W_uvw.T
