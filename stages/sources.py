"""DVC stage `sources`: the list of inputs ingest reads, with content hashes (`data/sources.json`).

Runs on every `dvc repro` (`always_changed: true`); the file changes only when the inputs do, so a mesh
added to, removed from or edited in `objects.root` reruns ingest and everything after it.

    python stages/sources.py                               # reads params.yaml (dvc repro)
    python stages/sources.py objects=files objects.root=/data/ModelNet40
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("sources", "bakgrasp.pipeline.ingest:run_sources")  # imported after the arguments are read
