"""Learning: reading the shards, training the TOG-CNN, the evaluation's metrics and baselines (the stages:
:mod:`bakgrasp.pipeline.shard`, :mod:`~bakgrasp.pipeline.train`, :mod:`~bakgrasp.pipeline.evaluate`)."""
