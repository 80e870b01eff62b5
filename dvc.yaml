# The bakgrasp pipeline. Each stage declares exactly the params sections it reads, so DVC reruns only
# what changed. Stages run `python` from the project venv (`make repro` puts .venv/bin first on PATH).
metrics:
  - reports/ingest.json

stages:
  ingest:
    cmd: python stages/ingest.py
    deps:
      - stages/ingest.py
      - src/bakgrasp/catalog.py
      - src/bakgrasp/objects
    params:
      - seed
      - objects
      - voxel
      - ingest
      - paths
    outs:
      - data/objects:
          persist: true   # resumable: object files made with the same params are reused
    metrics:
      - reports/ingest.json:
          cache: false
    plots:
      - reports/ingest/gallery.png:
          cache: false
