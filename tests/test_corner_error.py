"""Corner errors against the projected truth: the pattern scale and the projection."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics, project
from pipeline.vision.corner_error import corner_errors, pattern_scale, project_corners
from pipeline.vision.synthetic import look_at_T_W_C


def test_pattern_scale_recovers_a_similarity_and_ignores_the_shift(cfg) -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 600, (35, 2))
    c, rot = np.array([300.0, 200.0]), np.deg2rad(0.7)
    R = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    d = (p - c) @ R.T * 0.999 + c + [2.0, -1.0]  # 0.1 % smaller, turned and shifted
    assert pattern_scale(d, p) == pytest.approx(0.999, abs=1e-12)
    e = corner_errors({0: d, 1: p.copy()}, {0: p, 1: p, 2: p})
    assert e.n_frames == 2 and e.scale_error_pct == pytest.approx(-0.05, abs=1e-9)
    assert corner_errors({}, {0: p}).n_frames == 0


def test_projection_is_the_pinhole_one_without_a_lens_and_moves_with_one(cfg) -> None:
    K = intrinsics(cfg.camera, 640, 360).K
    T = look_at_T_W_C([0.3, -0.2, 2.0], [0.0, 0.0, 0.0], 0.4)
    X = board_corners_W(cfg.board)
    np.testing.assert_allclose(project_corners(K, np.zeros(5), T, X), project(K, T, X), atol=1e-9)
    barrel = project_corners(K, np.array([-0.1, 0, 0, 0, 0]), T, X)
    r_pin = np.linalg.norm(project(K, T, X) - K[:2, 2], axis=1)
    r_barrel = np.linalg.norm(barrel - K[:2, 2], axis=1)
    assert np.all(r_barrel <= r_pin + 1e-9) and r_barrel.sum() < r_pin.sum() - 5.0  # inwards
