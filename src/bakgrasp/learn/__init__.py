"""Learning: reading the shards, training the TOG-CNN, the evaluation's metrics and baselines."""
