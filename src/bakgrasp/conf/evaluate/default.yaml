split: test
precision_at: 100            # P@k for the stability scores (docs/metrics.md)
figure_objects: 4            # test objects in reports/eval/objects.png
device: auto
bootstrap: 1000              # resamples of the test objects for the 95 % intervals (percentile bootstrap)
seed: ${seed}
views: full                  # full (the dataset meshes) | perceived (one noisy depth view each, as the robot sees them)
