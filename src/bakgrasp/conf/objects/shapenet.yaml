# ShapeNetCore: <root>/<synset>/<model_id>/models/model_normalized.obj (v2) or .../model.obj (v1).
defaults:
  - /objects_base@_here_
  - _self_
source: shapenet
root: null               # objects.root=/path/to/ShapeNetCore.v2
per_category: null
scale: category
units: m
size_tolerance: 2.0
max_failed_fraction: 0.5   # real datasets hold bad files: each is listed under skipped in reports/ingest.json
synsets:                 # synset id -> catalog category (add ShapeNetSem/other ids here)
  "02876657": bottle
  "02946921": can
  "03797390": mug
  "03624134": knife
