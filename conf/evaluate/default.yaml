split: test
precision_at: 100            # P@k for the stability scores (docs/metrics.md)
figure_objects: 4            # test objects in reports/eval/objects.png
device: auto
