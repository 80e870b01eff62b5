"""DVC stage `bo_bench`: BO with SE, k_phi, k_sum and BAK on the paper's synthetic benchmarks + phi study.

python stages/bo_bench.py                                        # reads params.yaml (dvc repro)
python stages/bo_bench.py bench=ackley2d bo.runs=8               # Hydra overrides on conf/
python stages/bo_bench.py -m bench=ackley2d,rastrigin10d bo.method=se,bak hydra/launcher=joblib
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("bo_bench", "bakgrasp.pipeline.bo_bench:run_bo_bench")  # imported after the arguments are read
