"""Grasp simulation: gripper model, PyBullet world, grasp sampling, closing, stability metrics, the depth camera."""
