seed: 0
paths:
  data: data
  reports: reports
profile:
  name: quick
  objects_per_category: 4
  objects_total:
objects:
  categories: all
  per_category: 4
  total:
  seed: 0
  max_faces: 500000
  max_file_mb: 200
  source: procedural
  scale: category
voxel:
  resolution: 50
  padding: 1
ingest:
  gallery:
    per_category: 2
    max_objects: 26
executor:
  name: local
  workers:
tracking:
  enabled: true
  uri:
  experiment_prefix: bakgrasp
