"""The architecture, enforced: layers import one way, heavy frameworks stay in their corners.

Layers, lowest first (docs/architecture.md). A module may import project modules of its own layer
or of lower ones only; the three middle layers (simulation, vision, estimators) are peers that do
not import each other, except that estimators consume the vision layer's pose type. The pure
layers neither import nor call file IO (``open``, ``np.load``, ``Path.read_text``, ...).
``blender/`` (run inside Blender) may import ``pipeline``'s base, pure and files layers only.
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
            "pipeline.entry",
            "pipeline.config",
            "pipeline.config_sections",
            "pipeline.config_render",
            "pipeline.sun",  # the sun's place and light: the world config resolves them
            "pipeline.configio",
            "pipeline.seeds",
            "pipeline.specs",
        ),
    ),  # fmt: skip
    (
        "maths",
        1,
        (
            "pipeline.geometry",
            "pipeline.camera",
            "pipeline.board",  # the board's and the world's shapes (a world-builder module)
            "pipeline.clutter",
            "pipeline.metrics",
            "pipeline.timestamps",
            "pipeline.pose_spline",
            "pipeline.passes",  # ground-truth passes: segmentation, normals, motion field
            "pipeline.supersample",  # a supersampled render's sub-pixels brought to its pixels
        ),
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
    ("closed_loop", 3, ("pipeline.flight", "pipeline.replay")),  # flights: simulation + filter
    ("files", 4, ("pipeline.files",)),
    ("report", 5, ("pipeline.report",)),
    (
        "rl",
        6,
        ("pipeline.envs", "pipeline.controllers.ppo_train", "pipeline.controllers.validation"),
    ),
    ("stages", 7, ("pipeline.stages", "pipeline.cli", "pipeline.__main__")),
    ("blender", 8, ("blender",)),  # the Blender side: its own rule, BLENDER_MAY_IMPORT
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
IMPURE_STDLIB = {"subprocess", "tempfile", "shutil", "matplotlib", "yaml", "glob"}
#: calls that touch the file system, banned in a pure layer: builtins, ``module.function``
#: (for the modules as imported: np, numpy, cv2, os) and methods of any object (Path's)
IO_BUILTINS = {"open"}
IO_FUNCTIONS = {
    "np": {"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt", "genfromtxt",
           "fromfile", "memmap"},
    "cv2": {"imread", "imwrite", "imreadmulti", "VideoCapture", "VideoWriter"},
    "os": {"open", "remove", "unlink", "rename", "replace", "makedirs", "mkdir", "listdir",
           "scandir", "walk", "rmdir"},
}  # fmt: skip
IO_FUNCTIONS["numpy"] = IO_FUNCTIONS["np"]
IO_METHODS = {"read_text", "read_bytes", "write_text", "write_bytes", "open", "tofile",
              "iterdir", "glob", "rglob", "mkdir", "unlink", "touch", "rmdir", "is_file",
              "is_dir", "exists"}  # fmt: skip
#: the pipeline layers blender/ may import (never report, rl, a stage or the CLI)
BLENDER_MAY_IMPORT = {"base", "maths", "simulation", "vision", "estimators", "closed_loop", "files"}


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


def file_io_calls(path: Path, text: str | None = None) -> list[tuple[int, str]]:
    """(line, call) of every call in ``path`` that touches the file system (:data:`IO_BUILTINS`,
    :data:`IO_FUNCTIONS`, :data:`IO_METHODS`)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id in IO_BUILTINS:
            out.append((node.lineno, f"{f.id}()"))
        elif isinstance(f, ast.Attribute):
            owner = f.value.id if isinstance(f.value, ast.Name) else None
            if owner in IO_FUNCTIONS:
                if f.attr in IO_FUNCTIONS[owner]:
                    out.append((node.lineno, f"{owner}.{f.attr}()"))
            elif f.attr in IO_METHODS:
                out.append((node.lineno, f".{f.attr}()"))
    return out


def violations(path: Path, text: str | None = None) -> list[str]:
    """Every import of ``path`` (its source: ``text``, else the file) that breaks the table,
    and every file-IO call of a pure layer's module."""
    me = module_name(path)
    mine = layer_of(me)
    if mine is None:
        return [f"{me}: not in the layer table (add it to LAYERS)"]
    my_layer, my_rank = mine
    bad = []
    if my_layer in PURE_LAYERS:
        bad += [f"{path.relative_to(ROOT)}:{line}: {me} ({my_layer}) calls {call} (a pure layer "
                "does no file IO: the files layer reads and writes)"
                for line, call in file_io_calls(path, text)]  # fmt: skip
    for line, mod in imports(path, text):
        top = mod.split(".")[0]
        where = f"{path.relative_to(ROOT)}:{line}: {me} ({my_layer}) imports {mod}"
        if top in FORBIDDEN_EVERYWHERE and my_layer != "blender":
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
        if my_layer == "blender":
            if their_layer not in BLENDER_MAY_IMPORT:
                bad.append(where + f" ({their_layer}: blender/ imports pipeline's base, pure "
                           "and files layers only)")  # fmt: skip
        elif their_rank > my_rank:
            bad.append(where + f" ({their_layer}, a higher layer)")
        elif their_rank == my_rank and their_layer != my_layer:
            if not any(my_layer == a and mod.startswith(b) for a, b in PEER_EXCEPTIONS):
                bad.append(where + f" ({their_layer}, a peer layer)")
    return bad


def sources() -> list[Path]:
    files = sorted(PIPELINE.rglob("*.py")) + sorted((ROOT / "blender").rglob("*.py"))
    assert len(files) > 40 and any(p.parent.name == "blender" for p in files), "no sources"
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
        ("metrics.py", "open('metrics.csv')", "calls open() (a pure layer does no file IO"),
        ("estimators/ekf.py", "np.load('P.npy')", "calls np.load()"),
        ("controllers/ppo.py", "np.savez('p.npz', a=1)", "calls np.savez()"),
        ("vision/detect.py", "Path('a.png').read_bytes()", "calls .read_bytes()"),
        ("flight.py", "Path('a.csv').write_text('')", "calls .write_text()"),
        (
            "../blender/render.py",
            "from pipeline.stages.common import launch_renderer",
            "blender/ imports pipeline's base, pure and files layers only",
        ),
        ("../blender/_cli.py", "from pipeline.cli import main", "stages: blender/"),
        ("../blender/scene.py", "from pipeline.report import plots", "report: blender/"),
    ],
)
def test_the_checker_flags_a_bad_import(module, added, why):
    """Each rule fails when broken: the module's real source plus one offending line."""
    path = (PIPELINE / module).resolve()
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


#: the longest a module of ``pipeline/`` may be [lines]: past it, it holds more than one job
MAX_MODULE_LINES = 500


def test_no_module_of_the_pipeline_is_over_500_lines() -> None:
    long = {str(p.relative_to(ROOT)): n for p in PIPELINE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}  # fmt: skip
    assert not long, long
