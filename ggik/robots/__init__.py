"""Robots: URDF loading, the five built-in arms and batched forward kinematics."""

from __future__ import annotations

import json
import os
from functools import cache
from importlib import resources
from pathlib import Path

from .._io import atomic_write_text
from .robot import Robot, sample_uniform
from .urdf_chain import RobotError, chain_from_dict, chain_to_dict, read_chain

__all__ = [
    "Robot",
    "RobotError",
    "load_robot",
    "list_robots",
    "builtin_urdf_path",
    "sample_uniform",
    "write_builtin_chains",
]

# Built-in robots: name -> (base_link, ee_link) of the shipped kinematics-only URDF.
_BUILTIN = {
    "kuka": ("lbr_iiwa_link_0", "ee_link"),
    "lwa4d": ("lwa4d_base_link", "lwa4d_ee_link"),
    "lwa4p": ("lwa4p_base_link", "lwa4p_ee_link"),
    "panda": ("panda_link0", "panda_link8"),
    "ur10": ("base_link", "ee_link"),
}


# The built-in robots' chains as read_chain reads them from their URDFs, so that loading one
# skips the URDF reader's import (yourdfpy imports trimesh and scipy: about 2 s). Written by
# write_builtin_chains; tests/test_robots.py checks it against the URDFs.
_BUILTIN_CHAINS = "chains.json"


def list_robots() -> list[str]:
    """Names of the built-in robots, sorted."""
    return sorted(_BUILTIN)


def builtin_urdf_path(name: str) -> Path:
    """Path of a built-in robot's kinematics-only URDF file (shipped inside the package)."""
    if name not in _BUILTIN:
        raise RobotError(f"unknown robot {name!r}; built-in robots: {', '.join(list_robots())}")
    return Path(str(resources.files("ggik.robots") / "urdf" / f"{name}.urdf"))


def write_builtin_chains(path: str | Path | None = None) -> Path:
    """Read every built-in robot's URDF (with its design-table links) and write the chains
    to ``path`` (default: the package's own table, ``ggik/robots/urdf/chains.json``, which
    :func:`load_robot` reads instead of the URDF). Run after changing a built-in URDF:
    ``python -c "import ggik.robots as r; r.write_builtin_chains()"``."""
    path = Path(path) if path is not None else _chains_path()
    table = {
        name: chain_to_dict(read_chain(builtin_urdf_path(name), base, ee))
        for name, (base, ee) in sorted(_BUILTIN.items())
    }
    rows = ",\n".join(f" {json.dumps(name)}: {json.dumps(chain)}" for name, chain in table.items())
    atomic_write_text(path, "{\n" + rows + "\n}\n")  # a robot per line
    _builtin_chains.cache_clear()
    return path


def _chains_path() -> Path:
    """Where the package's chain table lives: beside the built-in URDFs."""
    return builtin_urdf_path("panda").with_name(_BUILTIN_CHAINS)


@cache
def _builtin_chains() -> dict:
    """The table, or {} where it is missing or unreadable (the robots are then read from their
    URDFs, only slower)."""
    try:
        table = json.loads(_chains_path().read_text())
    except (OSError, ValueError):
        return {}
    return table if isinstance(table, dict) else {}


def load_robot(
    name_or_path: str | Path, base_link: str | None = None, ee_link: str | None = None
) -> Robot:
    """Load a built-in robot by name or any serial revolute arm from a URDF path.

    Args:
        name_or_path: one of :func:`list_robots`, or a path to a ``.urdf`` file.
        base_link, ee_link: chain ends. For a file they default to the tree's root and its
            only leaf below ``base_link`` (an error lists the candidates where that is
            ambiguous); for a built-in robot, to the links of the design table.
    Returns:
        a :class:`Robot` (float32 buffers; ``.double()`` for float64).
    Raises:
        RobotError: unknown name, unreadable file, or a chain ggik cannot handle.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise TypeError(f"load_robot expects a robot name or a URDF path, got {name_or_path!r}")
    key = os.fspath(name_or_path)
    if key in _BUILTIN and not Path(key).is_file():
        base, ee = _BUILTIN[key]
        table = _builtin_chains()
        if key in table and base_link in (None, base) and ee_link in (None, ee):
            chain = chain_from_dict(table[key])  # what read_chain reads, without its import
        else:
            chain = read_chain(builtin_urdf_path(key), base_link or base, ee_link or ee)
        return Robot(chain, source=key, name=key)
    path = Path(key).expanduser()
    if path.is_dir():
        raise RobotError(f"{key!r} is a directory, not a URDF file or a built-in robot name")
    if path.suffix.lower() not in (".urdf", ".xml") and not path.is_file():
        raise RobotError(
            f"unknown robot {key!r}: not a built-in name ({', '.join(list_robots())}) "
            "and not a URDF file"
        )
    chain = read_chain(path, base_link, ee_link)
    return Robot(chain, source=str(path.resolve()))
