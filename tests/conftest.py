import importlib.metadata
from pathlib import Path

import pytest
import torch

import ggik  # noqa: F401  (warms up cos/sin before any test; see ggik._numerics)


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    yield


def _erd_root():
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or []:
        if str(f).endswith("robots/panda_description/urdf/panda.urdf"):
            return Path(dist.locate_file(f)).parents[2]
    return None


@pytest.fixture(scope="session")
def erd_robots() -> Path:
    """The robots/ folder of the example-robot-data package (a test oracle)."""
    root = _erd_root()
    if root is None:
        pytest.fail("example-robot-data is a dev dependency; install the project with .[dev]")
    return root
