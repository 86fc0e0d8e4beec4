"""A generated corpus of malformed configs and command lines, fed to every CLI entry.

The config corpus is generated from ``configs/default.yaml`` itself: at every key of every
depth a misspelt key, a value of the wrong type, and (for numbers) a non-finite or non-integer
value; plus YAML syntax errors and binary, empty-named, missing and directory files. Each
overlay goes to one stage's entry in turn (simulate, calibrate, train, detect, evaluate,
develop, paper, render, and the sweep and dataset files' ``base`` blocks). The command-line
corpus gives every option of every stage a wrong type, an unknown option, a missing value.

Every case must return exit code 2 with exactly one line ``error: ...`` on stderr, raise no
exception (no traceback), and leave the corpus directory exactly as it was. The cases run in
this process through :func:`pipeline.cli.main` (the real parser and stages; a few ms each);
``tests/test_misuse.py`` runs 76 more, one per entry point as its own process.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import shutil
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from pipeline.cli import main as cli_main
from pipeline.config import config_from_layers, config_to_dict, load_config
from pipeline.configio import load_yaml
from pipeline.errors import ConfigError
from pipeline.files import rundir
from pipeline.files.tum import format_tum
from pipeline.stages import STAGES

pytestmark = pytest.mark.slow


def _leaves(d: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """Every key path of the default config with its value (mappings too, before their keys)."""
    if isinstance(d, dict):
        if path:
            yield path, d
        for k, v in d.items():
            yield from _leaves(v, (*path, str(k)))
    else:
        yield path, d


def _overlay(path: tuple[str, ...], value: Any) -> dict[str, Any]:
    out: Any = value
    for part in reversed(path):
        out = {part: out}
    return dict(out)


def _wrong_type(value: Any) -> Any:
    if isinstance(value, bool):
        return "sometimes"
    if isinstance(value, (int, float)):
        return "twelve"
    if isinstance(value, str):
        return 12
    if isinstance(value, list):
        return "a list, really"
    if isinstance(value, dict):
        return [1, 2, 3]
    raise AssertionError(value)


#: mappings whose keys the user names (a new key adds an entry)
USER_NAMED = {("render", "presets"), ("trajectories",)}


def config_corpus() -> dict[str, str]:
    """name -> YAML text of an overlay that is wrong in one way."""
    default = config_to_dict(load_config())
    cases: dict[str, str] = {}
    for path, value in _leaves(default):
        name = ".".join(path)
        cases[f"type {name}"] = yaml.safe_dump(_overlay(path, _wrong_type(value)))
        parent, leaf = path[:-1], path[-1]
        if parent not in USER_NAMED:  # a new preset or trajectory name is not a misspelling
            cases[f"misspelt {name}"] = yaml.safe_dump(_overlay((*parent, leaf + "x"), value))
        if isinstance(value, float):
            cases[f"nan {name}"] = yaml.safe_dump(_overlay(path, float("nan")))
            cases[f"inf {name}"] = yaml.safe_dump(_overlay(path, float("-inf")))
        if isinstance(value, int) and not isinstance(value, bool):
            cases[f"fraction {name}"] = yaml.safe_dump(_overlay(path, 2.5))
        if isinstance(value, list) and value:  # only where the length is fixed
            short = _overlay(path, value[:-1] or "x")
            try:
                config_from_layers([(short, "probe")])
            except ConfigError:
                cases[f"short {name}"] = yaml.safe_dump(short)
    for i, text in enumerate(["sim: {rate_hz: [100\n", "a: b: c\n", "- 1\n- 2\n", "{{{\n",
                              "sim:\n\trate_hz: 100\n", "42\n", "'just a string'\n"]):  # fmt: skip
        cases[f"yaml {i}"] = text
    return cases


CONFIGS = config_corpus()

#: how each stage takes a config overlay (``{cfg}``: the overlay's file name)
ENTRIES: dict[str, list[str]] = {
    "simulate": ["simulate", "--traj", "hover", "--run", "new", "--config", "{cfg}"],
    "calibrate": ["calibrate", "--config", "{cfg}", "--out", "calib.yaml", "--synthetic"],
    "train": ["train", "--config", "{cfg}", "--run", "t"],
    "import": ["import", "--tum", "good.tum", "--run", "new", "--config", "{cfg}"],
    "detect": ["detect", "--run", "run", "--config", "{cfg}"],
    "evaluate": ["evaluate", "--run", "run", "--config", "{cfg}", "--vision", "none"],
    "develop": ["develop", "--run", "run", "--config", "{cfg}"],
    "paper": ["paper", "--out", "p", "--config", "{cfg}", "--vision", "none"],
    "sweep": ["sweep", "--config", "sweep-{cfg}", "--out", "s"],
    "dataset": [
        "dataset",
        "--config",
        "dataset-{cfg}",
        "--out",
        "d",
        "--flights",
        "1",
        "--serial",
    ],  # fmt: skip
}


def _config_cases() -> list[tuple[str, list[str]]]:
    stages = list(ENTRIES)
    cases = []
    for i, name in enumerate(CONFIGS):
        stage = stages[i % len(stages)]
        if name.startswith("yaml") and stage in ("sweep", "dataset"):
            stage = "simulate"  # a sweep/dataset file's own YAML is checked apart (below)
        file = f"c{i:04d}.yaml"
        cases.append((f"{stage}: {name}", [a.format(cfg=file) for a in ENTRIES[stage]]))
    for stage, argv in ENTRIES.items():  # files that are not YAML configs at all
        for bad in ("missing.yaml", "binary.yaml", "a_dir", "nowhere/config.yaml"):
            argv2 = [a.replace("sweep-{cfg}", "{cfg}").replace("dataset-{cfg}", "{cfg}")
                     for a in argv]  # fmt: skip
            cases.append((f"{stage}: config {bad}", [a.format(cfg=bad) for a in argv2]))
    return cases


def _stage_parser(stage: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    importlib.import_module(STAGES[stage][0]).add_arguments(p)
    return p


#: a valid base command line per stage, to which one wrong option is added
VALID = {
    "simulate": ["--traj", "hover", "--run", "new"],
    "render": ["--run", "run"],
    "develop": ["--run", "run"],
    "calibrate": ["--out", "calib.yaml", "--synthetic"],
    "detect": ["--run", "run"],
    "evaluate": ["--run", "run", "--vision", "none"],
    "sweep": ["--config", "sweep-ok.yaml", "--out", "s"],
    "gallery": ["--config", "gallery.yaml", "--out", "g.png", "--work", "g"],
    "dataset": ["--config", "dataset-ok.yaml", "--out", "d", "--flights", "1", "--serial"],
    "paper": ["--out", "p", "--vision", "none"],
    "train": ["--run", "t"],
    "import": ["--tum", "good.tum", "--run", "new"],
    "export-policy": ["--from", "missing.npz", "--to", "p.npz"],
}
#: values that are wrong for any option of the type, and for options whose range we know
BAD_NUMBERS = {"int": ["abc", "1.5", ""], "float": ["abc", "nan", "inf", "-inf", ""]}
BAD_RANGES = {
    "--duration": ["0", "-1", "1e12"], "--seed": ["-1"], "--threads": ["-2"],
    "--flights": ["0", "-3"], "--workers": ["0", "-1"], "--timesteps": ["0", "-10"],
}  # fmt: skip


def _cli_cases() -> list[tuple[str, list[str]]]:
    cases: list[tuple[str, list[str]]] = [("no stage", []), ("unknown stage", ["simulat"])]
    for stage in STAGES:
        if stage not in VALID:
            continue
        base = VALID[stage]
        cases.append((f"{stage}: unknown option", [stage, *base, "--bogus"]))
        cases.append((f"{stage}: stray argument", [stage, *base, "stray"]))
        parser = _stage_parser(stage)
        required = [a for a in parser._actions if a.required]
        if required:
            cases.append((f"{stage}: no arguments", [stage]))
        for action in parser._actions:
            if not action.option_strings or action.nargs == 0 or action.dest == "help":
                continue
            opt = action.option_strings[-1]
            without = _drop(base, opt)
            cases.append((f"{stage}: {opt} without a value", [stage, *without, opt]))
            kind = {int: "int", float: "float"}.get(action.type)  # type: ignore[call-overload]
            for value in BAD_NUMBERS.get(kind or "", []) + BAD_RANGES.get(opt, []):
                cases.append((f"{stage}: {opt} {value!r}", [stage, *without, opt, value]))
            if action.choices:
                cases.append((f"{stage}: {opt} not a choice", [stage, *without, opt, "zzz"]))
    return cases


def _drop(argv: list[str], opt: str) -> list[str]:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == opt:
            skip = True
            continue
        out.append(a)
    return out


CASES = _config_cases() + _cli_cases()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory, hover_run) -> Path:
    d = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(hover_run(0.3), d / "run")
    gt = rundir.read_groundtruth(rundir.RunPaths(d / "run"))
    (d / "good.tum").write_text(format_tum(gt.timestamps_ns, gt.p_W, gt.q_WB))
    for i, text in enumerate(CONFIGS.values()):
        (d / f"c{i:04d}.yaml").write_text(text)  # (inputs: snapshotted by their folder)
        try:
            overlay = yaml.safe_load(text)
        except yaml.YAMLError:
            continue
        sweep = {"sweep": {"trajectory": "hover", "duration_s": 0.3, "preset": "test"},
                 "base": overlay, "settings": [{"name": "a", "set": {}}]}  # fmt: skip
        (d / f"sweep-c{i:04d}.yaml").write_text(yaml.safe_dump(sweep))
        dataset = {"dataset": {"preset": "test", "duration_s": 0.3}, "base": overlay}
        (d / f"dataset-c{i:04d}.yaml").write_text(yaml.safe_dump(dataset))
    (d / "sweep-ok.yaml").write_text(yaml.safe_dump({
        "sweep": {"trajectory": "hover", "duration_s": 0.3, "preset": "test"},
        "settings": [{"name": "a", "set": {}}]}))  # fmt: skip
    (d / "dataset-ok.yaml").write_text(yaml.safe_dump({"dataset": {"preset": "test"}}))
    (d / "binary.yaml").write_bytes(bytes(range(256)) * 8)
    (d / "a_dir").mkdir()
    return d


@functools.cache
def _folders(root: Path) -> tuple[Path, ...]:
    """The corpus's folders, listed once (a case that adds one changes the root's mtime)."""
    with os.scandir(root) as entries:  # the entries' types without a stat each (3,900 of them)
        return tuple(Path(e.path) for e in entries if e.is_dir(follow_symlinks=False))


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime) of the corpus folder (a file added, removed or renamed in it changes its
    mtime), of every folder in it and of the run's files."""
    paths = [root, *_folders(root), *(root / "run").rglob("*")]
    out = {}
    for p in paths:
        st = p.stat()
        out[str(p)] = (st.st_size if stat.S_ISREG(st.st_mode) else -1, st.st_mtime_ns)
    return out


def test_the_corpus_is_large_and_reaches_every_entry() -> None:
    assert len(CASES) >= 200
    reached = {argv[0] for _, argv in CASES if argv}
    assert set(VALID) <= reached and set(ENTRIES) <= reached


@pytest.mark.parametrize(("name", "argv"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(name, argv, corpus, monkeypatch, capsys):
    if name.split(": ", 1)[-1] in CONFIGS:  # the overlay must be wrong on its own (no long runs)
        with pytest.raises(ConfigError):
            config_from_layers([(load_yaml(corpus / argv[argv.index("--config") + 1]), "case")])
    monkeypatch.chdir(corpus)
    before = _snapshot(corpus)
    code = cli_main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 2, (name, code, err)
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert _snapshot(corpus) == before, f"{name}: wrote something"
