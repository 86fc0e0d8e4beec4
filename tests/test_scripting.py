"""docs/scripting.md, run: every example block in order, and what each is said to give."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "scripting.md"

pytestmark = pytest.mark.bpy


def test_the_scripting_examples_run_and_give_what_they_say() -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 5
    ns: dict = {}
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), ns)  # noqa: S102 - the documentation's own code
    assert (ns["H"], ns["W"]) == (180, 320)
    assert ns["centre_depth_m"] == pytest.approx(2.0, abs=0.01)  # the print's top at z = 0
    assert ns["found"].found and np.median(ns["errors_px"]) < 0.3, ns["errors_px"]
    assert ns["errors_px"].max() < 1.0
    mount_z = ns["world"].cfg.camera.p_B_C_m[2]
    assert ns["hover_depth_m"] == pytest.approx(1.6 + mount_z, abs=0.01)
    np.testing.assert_allclose(ns["T_W_C_hover"][:3, 3], [0.0, 0.0, 1.6 + mount_z], atol=1e-9)
    assert ns["crate_depth_m"] == pytest.approx(2.0 - 0.4, abs=0.01)
    crate = ns["with_crate"].image.astype(float)
    assert np.abs(crate - ns["frame"].image).max() > 50  # the crate is in the picture
    assert ns["crate_px"] > 5000 and ns["crate_class"] == "other"  # its top alone: 75 x 75 px
    # the default sheet's 3 mm curl tilts its normals by 0.7° at the edge (measured: 0.37°
    # median, 0.85° at most with its sag and waves)
    assert ns["squares"].sum() > 10_000 and np.median(ns["board_tilt_deg"]) < 0.5
    assert ns["board_tilt_deg"].max() < 1.0, ns["board_tilt_deg"].max()


def test_a_bad_pose_is_a_one_line_error() -> None:
    from blender.api import World
    from pipeline.errors import InputError

    world = World.open()
    with pytest.raises(InputError, match="T_W_C: expected a finite 4 x 4"):
        world.set_camera_pose(np.full((4, 4), np.nan))
