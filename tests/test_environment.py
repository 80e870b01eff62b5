"""The set-up installed what the pipeline needs (`make` installs libusb for open3d, torch is the pin)."""

import importlib


def test_pinned_stack_imports():
    import torch

    assert torch.__version__.split("+")[0] == "2.13.0"
    for mod in (
        "open3d",
        "pybullet",
        "trimesh",
        "manifold3d",
        "botorch",
        "gpytorch",
        "mlflow",
        "dvc",
        "hydra",
        "sklearn",
        "ray",
    ):
        importlib.import_module(mod)


def test_open3d_works():
    import numpy as np
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(0).random((100, 3))))
    assert len(pc.points) == 100
