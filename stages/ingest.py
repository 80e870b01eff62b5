"""DVC stage `ingest`: meshes → aligned, scaled, part-labelled objects with 50³ voxels.

python stages/ingest.py                              # reads params.yaml (what dvc repro runs)
python stages/ingest.py objects.per_category=2       # Hydra overrides on conf/
python stages/ingest.py -m objects.categories=[mug],[pan] paths.data=outputs/sweep/data
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("ingest", "bakgrasp.pipeline.ingest:run_ingest")  # imported after the arguments are read
