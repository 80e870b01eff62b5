"""The MLflow "model from code" of the TOG-CNN scorer (:mod:`bakgrasp.pipeline.mlflow_model`): MLflow stores this
script with the model and runs it on load, so the logged model holds no pickled Python object."""

import mlflow

from bakgrasp.pipeline.mlflow_model import TOGCNNScorer

mlflow.models.set_model(TOGCNNScorer())
