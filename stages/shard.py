"""DVC stage `shard`: the dataset split by object (train/val/test, stratified by category), stored once.

python stages/shard.py                  # reads params.yaml (dvc repro)
python stages/shard.py key=value ...    # Hydra overrides of conf/ (also -m sweeps)
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("shard", "bakgrasp.pipeline.shard:run_shard")  # imported after the arguments are read
