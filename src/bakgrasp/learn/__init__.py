"""Learning: dataset shards, training of the TOG-CNN, the synthetic evaluation."""
