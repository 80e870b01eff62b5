"""DVC stage `simulate`: 4,500 grasps per object in PyBullet, stability metrics xi1-xi3, task labels.

python stages/simulate.py                                 # reads params.yaml (dvc repro)
python stages/simulate.py executor=ray                    # Ray: joins $RAY_ADDRESS or starts one
python stages/simulate.py sim.points=100 gripper.opening=0.08
"""

from bakgrasp.pipeline.stage import stage_main

if __name__ == "__main__":
    stage_main("simulate", "bakgrasp.pipeline.simulate:run_simulate")  # imported after the arguments are read
