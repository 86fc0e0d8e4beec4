"""The stages: one module per ``python -m pipeline STAGE``, each ``add_arguments`` + ``run_cli``.

Each stage's work is a function returning a typed result (tests call it); ``run_cli`` is the thin
shell. Shared helpers: :mod:`pipeline.files.runconfig` (the one config precedence rule and the run
block), :mod:`pipeline.files.atomic` (atomic files, directory swaps), :mod:`pipeline.seeds`
(random streams), :mod:`pipeline.stages.common` (launching the renderer).
"""

#: stage name -> (module, one-line help)
STAGES: dict[str, tuple[str, str]] = {
    "simulate": ("pipeline.stages.simulate", "fly a trajectory and write a run directory"),
    "render": ("pipeline.stages.render", "render a run's frames with Blender Cycles"),
    "fly": (
        "pipeline.stages.fly",
        "fly and render in one; with vision feedback each frame is rendered as it flies",
    ),
    "develop": ("pipeline.stages.develop", "apply the image sensor model to the linear frames"),
    "calibrate": ("pipeline.stages.calibrate", "render calibration views and estimate K"),
    "detect": ("pipeline.stages.detect", "board detection + PnP per frame: vision/poses.csv"),
    "evaluate": ("pipeline.stages.evaluate", "run the estimators on a run and score them"),
    "import": (
        "pipeline.stages.import_run",
        "a recorded trajectory (TUM, EuRoC) as a run: sensors simulated along it",
    ),
    "sweep": ("pipeline.stages.sweep", "one flight under a list of render/camera settings"),
    "gallery": ("pipeline.stages.gallery", "one contact sheet of the world's variety"),
    "dataset": (
        "pipeline.stages.dataset",
        "N seeded flights rendered on Ray, with Kalibr/TUM/ROS 2 exports",
    ),
    "paper": ("pipeline.stages.paper", "reproduce the paper's Tables III-V over several episodes"),
    "consistency": ("pipeline.stages.consistency", "the ekf's NEES averaged over many seeds"),
    "train": ("pipeline.stages.train", "train the PPO motor-force policy (stable-baselines3)"),
    "export-policy": ("pipeline.stages.export_policy", "copy a trained policy into the package"),
}
