"""DVC stage `evaluate`: maxF1 / MAP per task, RMSE / P@100 per stability score, on the test split.

python stages/evaluate.py                  # reads params.yaml (dvc repro)
python stages/evaluate.py key=value ...    # Hydra overrides of conf/ (also -m sweeps)
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("evaluate", "bakgrasp.pipeline.evaluate:run_evaluate")  # imported after the arguments are read
