"""The MLflow "model from code" of the TOG-CNN scorer (:mod:`bakgrasp.learn.mlflow_model`): MLflow stores this
script with the model and runs it on load, so the logged model holds no pickled Python object."""

import mlflow

from bakgrasp.learn.mlflow_model import TOGCNNScorer

mlflow.models.set_model(TOGCNNScorer())
