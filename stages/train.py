"""DVC stage `train`: the TOG-CNN, early stopping, a checkpoint per epoch (resumed).

python stages/train.py                  # reads params.yaml (dvc repro)
python stages/train.py train.lr=0.001 model.hidden=128   # Hydra overrides (also -m sweeps)
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("train", "bakgrasp.pipeline.train:run_train")  # imported after the arguments are read
