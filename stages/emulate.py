"""DVC stage `emulate`: the paper's robot experiments (top-10 and BO) in the emulated YuMi-like cell.

    python stages/emulate.py                  # reads params.yaml (dvc repro)
    python stages/emulate.py key=value ...    # Hydra overrides of conf/ (also -m sweeps)
"""
from bakgrasp.config import stage_main
from bakgrasp.emulate.stage import run_emulate

if __name__ == "__main__":
    stage_main("emulate", run_emulate)
