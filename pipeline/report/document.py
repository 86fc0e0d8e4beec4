"""``metrics.json``: the machine-readable result of one evaluation (strict JSON, NaN → null)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from typing import Any

import numpy as np

from pipeline.estimators.runner import Evaluation, vision_stats


def json_default(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def clean_json(x: Any) -> Any:
    """JSON-safe copy: NaN/inf become null (strict JSON)."""
    if isinstance(x, dict):
        return {k: clean_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean_json(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def metrics_document(res: Evaluation) -> dict[str, Any]:
    """The content of ``metrics.json``."""
    methods = {}
    for name, r in res.methods.items():
        d: dict[str, Any] = r.metrics.to_dict()
        d["ms_per_step"] = r.ms_per_step
        if r.nees:
            d["nees"] = {k: asdict(v) for k, v in r.nees.items()}
        d.update(r.extra)
        methods[name] = d
    return clean_json(
        json.loads(
            json.dumps(
                {
                    "run": res.run_name,
                    "trajectory": res.trajectory,
                    "seed": res.seed,
                    "conditions": res.conditions,
                    "metric_definitions": {
                        "position_paper": "mean over samples of mean_i |p_true,i - p_est,i|, "
                        "1e-1 m",
                        "quaternion_paper": "mean over samples of mean_i |q_true,i - s q_est,i|, "
                        "s = ±1 sign alignment, 1e-3",
                        "var": "variance over samples, in the reported unit squared",
                        "ate_rmse_m": "sqrt(mean |p_true - p_est|^2), no alignment (same frame W)",
                    },
                    "vision": {**vision_stats(res.vision), "accuracy": res.vision_accuracy},
                    "methods": methods,
                    "timing_ms_per_iteration": res.timing_ms,
                    "notes": list(res.notes),
                },
                default=json_default,
            )
        )
    )


def to_json_text(doc: dict[str, Any]) -> str:
    """The text of a JSON document as this project writes it (indent 1, strict)."""
    return json.dumps(clean_json(doc), indent=1, allow_nan=False, default=json_default) + "\n"
