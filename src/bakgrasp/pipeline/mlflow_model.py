"""The trained TOG-CNN as an MLflow model: a pyfunc that scores grasps, loadable by ``runs:/<id>/model`` or
``models:/<name>/<version>``.

Input (a dict of arrays, any real dtype — cast by :func:`model_inputs`): ``voxels`` [D, D, D] occupancy of
one object, ``transform`` [4, 4] its object → voxel-grid frame (``shards.objects[i]["transform"]``),
``grasps`` [G, 8] object-frame grasps (point, approach normal, roll ψ, standoff d).  Output: a DataFrame with one row
per
grasp, columns ``xi1``–``xi3`` (predicted stability ξ̂) and ``zeta_<task>`` (task suitability ζ̂, six tasks).

The weights travel as the ``model.pt`` file the train stage writes (weights-only torch file: loading it
never unpickles code); the pyfunc wrapper needs ``bakgrasp`` importable where it is loaded::

    import mlflow
    scorer = mlflow.pyfunc.load_model("models:/bakgrasp-togcnn/latest")
    scores = scorer.predict({"voxels": vox, "transform": T, "grasps": g})
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from .. import catalog
from ..model import load_model, model_space
from ..model import score_grasps as score
from .tracking import _git_commit

try:
    from mlflow.pyfunc import PythonModel
except ImportError:  # pragma: no cover - mlflow is a pinned dependency
    PythonModel = object  # type: ignore[assignment,misc]

COLUMNS = ["xi1", "xi2", "xi3", *(f"zeta_{t}" for t in catalog.TASKS)]


def score_grasps(
    model,
    meta: dict,
    path: str | Path,
    voxels: np.ndarray,
    transform: np.ndarray,
    grasps: np.ndarray,
    device: str = "cpu",
) -> np.ndarray:
    """[G, 3 + tasks]: ξ̂ and ζ̂ of object-frame ``grasps`` on one object's ``voxels``."""
    xi, z = score(model, voxels, transform, grasps, model_space(meta, path).d_scale, device)
    return np.concatenate([xi, z], axis=1)


def model_inputs(model_input: Any, resolution: int) -> dict[str, np.ndarray]:
    """The pyfunc's input checked and cast: ``voxels`` [D, D, D] → float32, ``transform`` [4, 4] and
    ``grasps`` [G, 8] → float64, from any real dtype (bool, integers, float16/32/64); an error names the
    field, its dtype or shape, and what it must be."""
    spec = {
        "voxels": ((resolution,) * 3, np.float32, f"occupancy [{resolution}, {resolution}, {resolution}]"),
        "transform": ((4, 4), np.float64, "object → voxel-grid frame [4, 4]"),
        "grasps": ((None, 8), np.float64, "object-frame grasps [G, 8]"),
    }
    if not hasattr(model_input, "keys"):
        raise TypeError(f"bakgrasp model input: a dict of arrays {list(spec)}, got {type(model_input).__name__}")
    out = {}
    for name, (shape, dtype, what) in spec.items():
        if name not in model_input:
            raise ValueError(f"bakgrasp model input: {name} is missing ({what})")
        a = np.asarray(model_input[name])
        if a.dtype.kind not in "biuf":
            raise ValueError(f"bakgrasp model input {name}: dtype {a.dtype}, expected real numbers ({what})")
        if a.ndim != len(shape) or any(s is not None and g != s for g, s in zip(a.shape, shape)):
            raise ValueError(f"bakgrasp model input {name}: shape {a.shape}, expected {what}")
        a = a.astype(dtype)
        if not np.isfinite(a).all():
            raise ValueError(f"bakgrasp model input {name}: NaN or infinite values")
        out[name] = a
    return out


@contextlib.contextmanager
def _without_type_hint_notice():
    """Drop exactly MLflow's "Add type hints to the `predict` method" notice, printed when the class below is
    defined (on every train run and every load): predict is untyped on purpose — MLflow would read type
    hints as an input schema and enforce exact dtypes, where :func:`model_inputs` casts.  A warnings filter
    cannot do it (MLflow resets the filters around that call), so the display hook skips it."""
    shown = warnings.showwarning

    def show(message, category, *args, **kwargs):
        if "Add type hints to the `predict` method" not in str(message):
            shown(message, category, *args, **kwargs)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


with _without_type_hint_notice():

    class TOGCNNScorer(PythonModel):
        """MLflow pyfunc around ``model.pt`` (artifact ``weights``); input checked by :func:`model_inputs`."""

        def load_context(self, context: Any) -> None:
            self.path = context.artifacts["weights"]
            self.model, self.meta = load_model(self.path, "cpu")
            self.model.requires_grad_(False)

        def predict(self, context, model_input, params=None):  # noqa: ARG002

            x = model_inputs(model_input, self.model.cfg.resolution)
            out = score_grasps(self.model, self.meta, self.path, x["voxels"], x["transform"], x["grasps"])
            return pd.DataFrame(out, columns=COLUMNS)


ALIAS = "pipeline"  # the registered version the pipeline's train stage made last


def log_scorer(
    weights: Path, example: dict[str, np.ndarray], registered_name: str | None, tags: dict[str, str] | None = None
) -> str:
    """Log ``weights`` as the active run's pyfunc model ``model`` (signature from ``example``); when
    ``registered_name`` is given, register it, point the alias ``pipeline`` at the new version and tag it
    (the git commit and ``tags``).  Returns the model's URI (``runs:/<run id>/model``)."""
    # lazy: MLflow takes ~2 s to import; only tracked runs need it
    import mlflow
    from mlflow.models import ModelSignature, infer_signature

    model, meta = load_model(weights, "cpu")
    # outputs only: MLflow would enforce the example's exact input dtypes; model_inputs checks and casts them
    sig = ModelSignature(
        outputs=infer_signature(
            example, pd.DataFrame(score_grasps(model, meta, weights, **example), columns=COLUMNS)
        ).outputs
    )
    requirements = [
        f"torch=={torch.__version__.split('+')[0]}",
        f"mlflow=={mlflow.__version__}",
        "numpy",
        "pandas",
        "bakgrasp",
    ]
    # "models from code": the model is the script mlflow_scorer.py, not a pickled object
    with _quiet_mlflow():
        info = mlflow.pyfunc.log_model(
            name="model",
            python_model=str(Path(__file__).with_name("mlflow_scorer.py")),
            artifacts={"weights": str(weights)},
            signature=sig,
            input_example=example,
            registered_model_name=registered_name,
            pip_requirements=requirements,
        )
    if registered_name and info.registered_model_version is not None:
        client, version = mlflow.MlflowClient(), str(info.registered_model_version)
        client.set_registered_model_alias(registered_name, ALIAS, version)
        for key, value in {"bakgrasp.commit": _git_commit() or "unknown", **(tags or {})}.items():
            client.set_model_version_tag(registered_name, version, key, str(value))
    return f"runs:/{mlflow.active_run().info.run_id}/model"


@contextlib.contextmanager
def _quiet_mlflow():
    """MLflow's chatter while logging a model (the type-hint warning, "Validating input example", the
    artifact progress bar, "Successfully registered model …") kept off the console; errors still raise."""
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
