"""The trained TOG-CNN as an MLflow model: a pyfunc that scores grasps, loadable by ``runs:/<id>/model`` or
``models:/<name>/<version>``.

Input (a dict of arrays, the signature's tensors): ``voxels`` [D, D, D] float32 occupancy of one object,
``transform`` [4, 4] its object → voxel-grid frame (``shards.objects[i]["transform"]``), ``grasps`` [G, 8]
object-frame grasps (point, approach normal, roll ψ, standoff d).  Output: a DataFrame with one row per
grasp, columns ``xi1``–``xi3`` (predicted stability ξ̂) and ``zeta_<task>`` (task suitability ζ̂, six tasks).

The weights travel as the ``model.pt`` file the train stage writes (weights-only torch file: loading it
never unpickles code); the pyfunc wrapper needs ``bakgrasp`` importable where it is loaded::

    import mlflow
    scorer = mlflow.pyfunc.load_model("models:/bakgrasp-togcnn/latest")
    scores = scorer.predict({"voxels": vox, "transform": T, "grasps": g})
"""
from __future__ import annotations

import contextlib

from pathlib import Path
from typing import Any

import numpy as np

from .. import catalog

try:
    from mlflow.pyfunc import PythonModel
except ImportError:  # pragma: no cover - mlflow is a pinned dependency
    PythonModel = object  # type: ignore[assignment,misc]

COLUMNS = ["xi1", "xi2", "xi3", *(f"zeta_{t}" for t in catalog.TASKS)]


def score_grasps(model, meta: dict, path: str | Path, voxels: np.ndarray, transform: np.ndarray,
                 grasps: np.ndarray, device: str = "cpu") -> np.ndarray:
    """[G, 3 + tasks]: ξ̂ and ζ̂ of object-frame ``grasps`` on one object's ``voxels``."""
    from ..model import model_space, score_grasps as score

    xi, z = score(model, voxels, transform, grasps, model_space(meta, path).d_scale, device)
    return np.concatenate([xi, z], axis=1)


class TOGCNNScorer(PythonModel):
    """MLflow pyfunc around ``model.pt`` (artifact ``weights``)."""

    def load_context(self, context: Any) -> None:
        from ..model import load_model

        self.path = context.artifacts["weights"]
        self.model, self.meta = load_model(self.path, "cpu")
        self.model.requires_grad_(False)

    def predict(self, context, model_input, params=None):  # noqa: ARG002 — untyped: MLflow reads type hints as a schema
        import pandas as pd

        missing = [k for k in ("voxels", "transform", "grasps") if k not in model_input]
        if missing:
            raise KeyError(f"bakgrasp model input lacks {missing}: give voxels [D,D,D], transform [4,4], grasps [G,8]")
        out = score_grasps(self.model, self.meta, self.path, model_input["voxels"], model_input["transform"],
                           model_input["grasps"])
        return pd.DataFrame(out, columns=COLUMNS)


def log_scorer(weights: Path, example: dict[str, np.ndarray], registered_name: str | None) -> str:
    """Log ``weights`` as the active run's pyfunc model ``model`` (signature from ``example``), register it
    under ``registered_name`` when given; returns the model's URI (``runs:/<run id>/model``)."""
    import mlflow
    import pandas as pd
    import torch
    from mlflow.models import infer_signature

    from ..model import load_model

    model, meta = load_model(weights, "cpu")
    sig = infer_signature(example, pd.DataFrame(score_grasps(model, meta, weights, **example), columns=COLUMNS))
    requirements = [f"torch=={torch.__version__.split('+')[0]}", f"mlflow=={mlflow.__version__}", "numpy", "pandas",
                    "bakgrasp"]
    # "models from code": the model is the script mlflow_scorer.py, not a pickled object
    with _quiet_mlflow():
        mlflow.pyfunc.log_model(name="model", python_model=str(Path(__file__).with_name("mlflow_scorer.py")),
                                artifacts={"weights": str(weights)}, signature=sig, input_example=example,
                                registered_model_name=registered_name, pip_requirements=requirements)
    return f"runs:/{mlflow.active_run().info.run_id}/model"


@contextlib.contextmanager
def _quiet_mlflow():
    """MLflow's chatter while logging a model (the type-hint warning, "Validating input example", the
    artifact progress bar, "Successfully registered model …") kept off the console; errors still raise."""
    import io
    import logging
    import os
    import warnings

    lg = logging.getLogger("mlflow")
    level, bar = lg.level, os.environ.get("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR")
    lg.setLevel(logging.WARNING)
    os.environ["MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"] = "false"
    try:
        with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore", UserWarning)
            yield
    finally:
        lg.setLevel(level)
        if bar is None:
            os.environ.pop("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", None)
        else:
            os.environ["MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"] = bar
