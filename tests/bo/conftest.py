"""The BO tests run in float64, as the engine does (the root conftest puts float32 back after each)."""

import pytest
import torch


@pytest.fixture(autouse=True)
def float64_default(torch_default_dtype):
    torch.set_default_dtype(torch.float64)
    yield
