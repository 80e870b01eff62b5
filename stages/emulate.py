"""DVC stage `emulate`: the paper's robot experiments (top-10 and BO) in the emulated YuMi-like cell.

python stages/emulate.py                  # reads params.yaml (dvc repro)
python stages/emulate.py key=value ...    # Hydra overrides of conf/ (also -m sweeps)
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("emulate", "bakgrasp.pipeline.emulate:run_emulate")  # imported after the arguments are read
