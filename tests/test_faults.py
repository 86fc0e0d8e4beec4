"""Faults mid-run: real processes killed (SIGKILL) at seeded random moments, and a full disk.

For each stage (simulate, render, evaluate, calibrate, sweep, dataset) one uninterrupted run is
the reference; then the same command is killed (4 kills for simulate, 2 for render, evaluate
and calibrate, 1 for the sweep and the dataset driver, whose modules test their resume too) —
the whole process group, Blender children included — at moments drawn uniformly over the
reference's duration, again and again in one directory (each rerun resumes what the last kill
left, and is killed in its turn); after every kill each file under its final name is checked
to be whole (PNGs decode to their end, EXRs open, CSVs have whole rows, YAML and JSON parse),
and the run that finally completes must equal the reference byte for byte (the files that
hold wall-clock timings are compared without them).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pipeline.files.manifest import sha256_file

pytestmark = [pytest.mark.slow, pytest.mark.bpy]

#: the kill moments' seed; each test draws from its own stream (keyed by its name), so the
#: tests are independent of their order and of the worker they run on
SEED = 14
#: files holding wall-clock times: compared without them (or not at all)
TIMING_FILES = {"render.csv", "poses_timing.csv", "report.md"}
PY = [sys.executable, "-m", "pipeline"]


def run_killed(cmd: list[str], cwd: Path, delay_s: float) -> float | None:
    """Run ``cmd``; SIGKILL its process group after ``delay_s``. None if it was killed, else
    the seconds it took to finish first."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        proc.wait(timeout=delay_s)
        return time.monotonic() - t0
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return None


def run_ok(cmd: list[str], cwd: Path) -> float:
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return time.monotonic() - t0


def final_files(root: Path) -> list[Path]:
    """Files under their final names (not inside or named as temporaries)."""
    out = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).parts
        if p.is_file() and not any(x.startswith((".tmp-", ".old-", ".")) for x in rel):
            out.append(p)
    return out


def check_whole(root: Path) -> None:
    """No truncated file under its final name."""
    import OpenEXR

    for p in final_files(root):
        data = p.read_bytes()
        if p.suffix == ".png":
            assert data.endswith(b"IEND\xaeB`\x82"), p
            assert cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) is not None
        elif p.suffix == ".exr":
            with OpenEXR.File(str(p)) as f:
                assert f.parts, p
        elif p.suffix == ".csv":
            text = data.decode()
            assert text.endswith("\n"), p
            widths = {ln.count(",") for ln in text.splitlines() if ln}
            assert len(widths) == 1, p
        elif p.suffix == ".yaml":
            yaml.safe_load(data)
        elif p.suffix == ".json":
            json.loads(data)


def _without_timings(doc: object) -> object:
    """A metrics document without its wall-clock figures (keys with an ``ms`` word)."""
    if isinstance(doc, dict):
        return {k: _without_timings(v) for k, v in doc.items() if "ms" not in k.split("_")}
    return doc


def digest(root: Path, skip: Callable[[Path], bool] = lambda p: False) -> dict[str, str]:
    """Relative path -> SHA-256 of every final file (metrics.json without its timings; a world
    cache's .blend only by name: Blender does not write a .blend byte for byte again, what is
    rendered from it is)."""
    out = {}
    for p in final_files(root):
        if p.name in TIMING_FILES or skip(p):
            continue
        if p.suffix == ".blend":
            out[p.relative_to(root).as_posix()] = "a world"
            continue
        if p.name == "metrics.json":
            doc = _without_timings(json.loads(p.read_text()))
            out[p.relative_to(root).as_posix()] = json.dumps(doc, sort_keys=True)
        else:
            out[p.relative_to(root).as_posix()] = sha256_file(p)
    return out


def kill_and_resume(tmp: Path, name: str, make: Callable[[Path], list[str]], out: str,
                    n_kills: int, prepare: Callable[[Path], None] = lambda d: None,
                    skip: Callable[[Path], bool] = lambda p: False) -> int:  # fmt: skip
    """Reference run, then chains of killed runs until ``n_kills`` kills hit (at most
    ``3 n_kills`` trials); returns the kills that hit.

    A chain starts in a fresh directory; each trial reruns the command in it and is killed at
    a moment drawn as a fraction of the reference's duration, so every kill after a chain's
    first lands on a run resuming what the previous kill left. After each kill every file under
    its final name must be whole; a trial that finishes before its kill (most often a resumed
    run with little left to do) closes the chain, and its outputs must equal the reference's;
    the last chain is run to its end. A fresh run that finishes before its kill (the machine's
    load fell since the reference) sets the duration anew.
    """
    rng = np.random.default_rng([SEED, zlib.crc32(name.encode())])
    ref = tmp / f"{name}-ref"
    ref.mkdir()
    prepare(ref)
    seconds = run_ok(make(ref), ref)
    want = digest(ref / out, skip)
    assert want

    def check_done(d: Path, k: int) -> None:
        got = digest(d / out, skip)
        assert got == want, (name, k, sorted(set(got) ^ set(want)) or
                             [f for f in got if got[f] != want.get(f)])  # fmt: skip
        assert not list((d / out).rglob(".tmp-*")) and not list(d.glob(".tmp-*")), (name, k)
        shutil.rmtree(d)

    hits, chain, d = 0, 0, tmp / f"{name}-0"
    for k in range(3 * n_kills):
        if hits == n_kills:
            break
        if chain == 0:
            d = tmp / f"{name}-{k}"
            d.mkdir()
            prepare(d)
        finished_s = run_killed(make(d), d, rng.uniform(0.1, 0.9) * seconds)
        if finished_s is None:
            hits, chain = hits + 1, chain + 1
            if (d / out).exists():
                check_whole(d / out)
            continue
        seconds = finished_s if chain == 0 else seconds
        check_done(d, k)
        chain = 0
    if chain:
        run_ok(make(d), d)
        check_done(d, -1)
    return hits


TINY_RENDER = {"render": {"presets": {"test": {"width_px": 96, "height_px": 54, "samples": 1}}}}


def _write(d: Path, name: str, data: dict) -> str:
    (d / name).write_text(yaml.safe_dump(data, sort_keys=False))
    return name


#: simulated runs by duration, each simulated once (as a process) and copied into every trial
_SIMULATED: dict[float, Path] = {}


@pytest.fixture(scope="module", autouse=True)
def _simulation_cache(tmp_path_factory: pytest.TempPathFactory):
    """Where :func:`_simulated` keeps the runs it simulated, for this module."""
    _SIMULATED.clear()
    _SIMULATED[-1.0] = tmp_path_factory.mktemp("simulated")
    yield
    _SIMULATED.clear()


def _simulated(d: Path, duration: float = 2.0) -> None:
    """``d/run``: a ``duration`` s hover at the tiny preset (``d/tiny.yaml``), simulated by
    ``python -m pipeline simulate`` once per duration and copied (the same bytes)."""
    _write(d, "tiny.yaml", TINY_RENDER)
    if duration not in _SIMULATED:
        src = _SIMULATED[-1.0] / f"hover-{duration}"
        src.mkdir()
        _write(src, "tiny.yaml", TINY_RENDER)
        run_ok([*PY, "simulate", "--traj", "hover", "--run", "run", "--duration", str(duration),
                "--config", "tiny.yaml"], src)  # fmt: skip
        _SIMULATED[duration] = src / "run"
    shutil.copytree(_SIMULATED[duration], d / "run")


def test_killed_simulate_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    def cmd(d: Path) -> list[str]:
        return [*PY, "simulate", "--traj", "random", "--run", "run", "--duration", "6", "--force"]

    assert kill_and_resume(tmp_path, "simulate", cmd, "run", 4) >= 3


def test_killed_render_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    def cmd(d: Path) -> list[str]:
        return [*PY, "render", "--run", "run", "--quality", "test", "--no-progress"]

    assert kill_and_resume(tmp_path, "render", cmd, "run", 2, _simulated) >= 2


def test_sigterm_to_the_stage_alone_stops_its_renderer_too(tmp_path: Path) -> None:
    """``kill PID`` of a rendering stage (not its group, as a scheduler or ``pkill`` does) ends
    its Blender child as well (exit 143, one line), and the rerun completes the run."""
    _simulated(tmp_path)  # 2 s: 21 frames
    cmd = [*PY, "render", "--run", "run", "--quality", "test", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    frames = tmp_path / "run" / "mav0" / "cam0" / "data"
    deadline = time.monotonic() + 300
    while not any(frames.glob("*.png")):
        assert proc.poll() is None and time.monotonic() < deadline, "no frame rendered"
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err.strip().splitlines()[-1] == "terminated", err
    time.sleep(1.0)
    with pytest.raises(ProcessLookupError):  # nothing left in its session: the renderer is gone
        os.killpg(proc.pid, 0)
    n_before = len(list(frames.glob("*.png")))
    assert 0 < n_before < 21
    run_ok(cmd, tmp_path)
    assert len(list(frames.glob("*.png"))) == 21


def test_killed_evaluate_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    def cmd(d: Path) -> list[str]:
        return [*PY, "evaluate", "--run", "run", "--vision", "synthetic"]

    def prepare(d: Path) -> None:
        _simulated(d, 8.0)

    assert kill_and_resume(tmp_path, "evaluate", cmd, "run", 2, prepare) >= 2


def test_killed_calibrate_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    def prepare(d: Path) -> None:
        _write(d, "calib.yaml", {"vision": {"calibration": {"n_images": 6}},
                                 "sim": {"altitude_m": 1.6}})  # fmt: skip

    def cmd(d: Path) -> list[str]:
        return [*PY, "calibrate", "--quality", "test", "--config", "calib.yaml", "--out",
                "out/calibration.yaml", "--cache", "out/cache"]  # fmt: skip

    assert kill_and_resume(tmp_path, "calibrate", cmd, "out", 2, prepare) >= 2


def test_killed_sweep_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    from tests.test_sweep import TINY

    def prepare(d: Path) -> None:
        _write(d, "sweep.yaml", {**TINY, "settings": TINY["settings"][:2]})

    def cmd(d: Path) -> list[str]:
        return [*PY, "sweep", "--config", "sweep.yaml", "--out", "out", "--no-progress"]

    def skip(p: Path) -> bool:  # the per-setting records and tables hold render seconds
        return p.name in ("results.csv", "sweep-setting.yaml", "sweep.yaml") or p.suffix == ".png"

    assert kill_and_resume(tmp_path, "sweep", cmd, "out", 1, prepare, skip) >= 1


def test_killed_dataset_driver_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    from tests.test_dataset import TINY

    def prepare(d: Path) -> None:  # one camera, no passes: what is killed is the driver
        base = {**TINY["base"], "camera": {}, "render": TINY_RENDER["render"]}
        spec = {**TINY, "base": base,
                "dataset": {**TINY["dataset"], "duration_s": 0.5, "shard_frames": 2}}  # fmt: skip
        _write(d, "dataset.yaml", spec)

    def cmd(d: Path) -> list[str]:
        return [*PY, "dataset", "--config", "dataset.yaml", "--out", "out", "--flights", "2",
                "--serial", "--no-progress"]  # fmt: skip

    assert kill_and_resume(tmp_path, "dataset", cmd, "out", 1, prepare) >= 1


# ---------------------------------------------------------------------------------------------
# A full disk


@pytest.fixture
def small_disk(tmp_path: Path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(mnt)],
                          capture_output=True, text=True)  # fmt: skip
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_is_one_line_and_leaves_no_partial_file(small_disk: Path, tmp_path) -> None:
    # simulate: a 20 s flight's CSVs (≈ 2 MB) do not fit in 600 kB
    proc = subprocess.run([*PY, "simulate", "--traj", "hover", "--run", str(small_disk / "run"),
                           "--duration", "20"], capture_output=True, text=True)  # fmt: skip
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert errors == [
        f"error: {small_disk / 'run'}/mav0/state_groundtruth_estimate0/data.csv: "
        "cannot write: No space left on device"
    ], errors  # the final name
    assert list(small_disk.iterdir()) == []  # nothing, not even a temporary
    # render: the frames fill the disk mid-run; every frame under its name is whole
    _simulated(tmp_path, 4.0)
    shutil.copytree(tmp_path / "run", small_disk / "run")
    proc = subprocess.run([*PY, "render", "--run", str(small_disk / "run"), "--quality", "test",
                           "--no-progress"], capture_output=True, text=True)  # fmt: skip
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert len(errors) == 1 and "No space left on device" in errors[0], proc.stderr
    check_whole(small_disk / "run")
    assert not list((small_disk / "run").rglob(".tmp-*"))
