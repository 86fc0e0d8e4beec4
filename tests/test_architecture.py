"""The architecture, enforced: layers import one way, heavy frameworks stay in their corners.

Layers, lowest first (docs/architecture.md). A module may import project modules of its own layer
or of lower ones only; the three middle layers (simulation, vision, estimators) are peers that do
not import each other, except that estimators consume the vision layer's pose type.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PIPELINE = ROOT / "pipeline"

#: (layer, rank, module prefixes); the longest matching prefix decides a module's layer
LAYERS: list[tuple[str, int, tuple[str, ...]]] = [
    (
        "base",
        0,
        (
            "pipeline",
            "pipeline.errors",
            "pipeline.config",
            "pipeline.config_sections",
            "pipeline.configio",
            "pipeline.seeds",
            "pipeline.specs",
        ),
    ),  # fmt: skip
    (
        "maths",
        1,
        ("pipeline.geometry", "pipeline.camera", "pipeline.metrics", "pipeline.timestamps"),
    ),  # fmt: skip
    (
        "simulation",
        2,
        (
            "pipeline.dynamics",
            "pipeline.sensors",
            "pipeline.trajectories",
            "pipeline.controllers",
            "pipeline.wind",
            "pipeline.motors",
            "pipeline.imaging",
        ),
    ),  # fmt: skip
    ("vision", 2, ("pipeline.vision",)),
    ("estimators", 2, ("pipeline.estimators",)),
    ("closed_loop", 3, ("pipeline.flight",)),  # the flight: simulation + the onboard filter
    ("files", 4, ("pipeline.files",)),
    ("report", 5, ("pipeline.report",)),
    (
        "rl",
        6,
        ("pipeline.envs", "pipeline.controllers.ppo_train", "pipeline.controllers.validation"),
    ),
    ("stages", 7, ("pipeline.stages", "pipeline.cli", "pipeline.__main__")),
]
#: peer imports allowed inside rank 2: (importer layer, imported module prefix)
PEER_EXCEPTIONS = {("estimators", "pipeline.vision.poses")}
#: third-party packages confined to layers
CONFINED = {
    "torch": {"rl"}, "gymnasium": {"rl"}, "stable_baselines3": {"rl"},
    "ray": {"stages"},  # the dataset stage's workers
    "rosbags": {"files"},  # the ROS 2 bag export
}  # fmt: skip
FORBIDDEN_EVERYWHERE = {"bpy", "mathutils", "bmesh"}  # Blender: only blender/
#: modules that are pure computation: no file system, no subprocess, no plotting
PURE_LAYERS = {"maths", "simulation", "vision", "estimators", "closed_loop"}
IMPURE_STDLIB = {"subprocess", "tempfile", "shutil", "matplotlib", "yaml"}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> tuple[str, int] | None:
    best: tuple[int, str, int] | None = None
    for name, rank, prefixes in LAYERS:
        for pre in prefixes:
            inside = module == pre or (pre != "pipeline" and module.startswith(pre + "."))
            if inside and (best is None or len(pre) > best[0]):
                best = (len(pre), name, rank)
    return None if best is None else (best[1], best[2])


def imports(path: Path, text: str | None = None) -> list[tuple[int, str]]:
    """(line, imported module) of every import in ``path``, function-level ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "pipeline":  # ``from pipeline import x``: x is a module
                out += [(node.lineno, f"pipeline.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, node.module))
    return out


def violations(path: Path, text: str | None = None) -> list[str]:
    """Every import of ``path`` (its source: ``text``, else the file) that breaks the table."""
    me = module_name(path)
    mine = layer_of(me)
    if mine is None:
        return [f"{me}: not in the layer table (add it to LAYERS)"]
    my_layer, my_rank = mine
    bad = []
    for line, mod in imports(path, text):
        top = mod.split(".")[0]
        where = f"{path.relative_to(ROOT)}:{line}: {me} ({my_layer}) imports {mod}"
        if top in FORBIDDEN_EVERYWHERE:
            bad.append(where + " (Blender lives in blender/)")
        if top in CONFINED and my_layer not in CONFINED[top]:
            bad.append(where + f" (only {sorted(CONFINED[top])} may)")
        if my_layer in PURE_LAYERS and top in IMPURE_STDLIB:
            bad.append(where + " (a pure layer does no file IO, subprocess or plotting)")
        if top != "pipeline":
            continue
        theirs = layer_of(mod)
        if theirs is None:
            continue
        their_layer, their_rank = theirs
        if their_rank > my_rank:
            bad.append(where + f" ({their_layer}, a higher layer)")
        elif their_rank == my_rank and their_layer != my_layer:
            if not any(my_layer == a and mod.startswith(b) for a, b in PEER_EXCEPTIONS):
                bad.append(where + f" ({their_layer}, a peer layer)")
    return bad


def sources() -> list[Path]:
    files = sorted(PIPELINE.rglob("*.py"))
    assert len(files) > 40, "no sources found"
    return files


def test_every_module_respects_the_layer_table():
    bad = [v for path in sources() for v in violations(path)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(
    ("module", "added", "why"),
    [
        ("geometry.py", "from pipeline.stages.evaluate import evaluate", "higher layer"),
        ("metrics.py", "from pipeline.files.rundir import read_csv", "higher layer"),
        ("estimators/ekf.py", "from pipeline.report import plots", "higher layer"),
        ("vision/detect.py", "import pipeline.estimators.runner", "peer layer"),
        ("dynamics.py", "import yaml", "pure layer"),
        ("files/rundir.py", "import torch", "only ['rl'] may"),
        ("camera.py", "import bpy", "Blender lives in blender/"),
    ],
)
def test_the_checker_flags_a_bad_import(module, added, why):
    """Each rule fails when broken: the module's real source plus one offending line."""
    path = PIPELINE / module
    assert not violations(path)
    found = violations(path, path.read_text() + "\n" + added + "\n")
    assert len(found) == 1 and why in found[0], found


def test_blender_code_lives_only_in_blender():
    users = {
        module_name(p)
        for p in ROOT.rglob("*.py")
        if ".venv" not in p.parts
        and any(m.split(".")[0] in FORBIDDEN_EVERYWHERE for _, m in imports(p))
    }
    assert users and all(u.startswith("blender.") or u.startswith("tests.") for u in users), users
