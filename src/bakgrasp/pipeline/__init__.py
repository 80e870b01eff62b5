"""The pipeline wing: what a DVC stage does around the domain code.

One module per stage (``ingest`` with ``sources``, ``simulate``, ``shard``, ``train``, ``evaluate``,
``bo_bench``, ``emulate``; ``sensitivity`` is the cell's study) holds its ``run_<stage>(cfg)``, the keys it
reads (``PARAMS``, as ``dvc.yaml`` declares them) and its reuse keys; ``stage`` is the entry every
``stages/<stage>.py`` calls; ``tracking`` and ``mlflow_model`` are MLflow; ``metrics`` and ``plotdata``
write DVC's metrics and plot files; ``readme`` generates the result pages; ``repro_check`` judges a rerun.

The domain wings (objects, sim, bo, planner, learn, emulate) never import this package
(``tests/test_layout.py``).
"""
