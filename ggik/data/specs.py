"""Robot lists as given in configs: built-in names, URDF paths, or mappings with chain ends."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from .._options import check_options
from ..robots import Robot, RobotError, load_robot

__all__ = ["RobotSpec", "normalize_robot_specs", "load_robots", "robot_fingerprint"]

# One entry of a robot list: "panda", "arm.urdf", or {path: arm.urdf, base_link: .., ee_link: ..}.
RobotSpec = str | Mapping

_SPEC_KEYS = ("path", "name", "base_link", "ee_link")


def normalize_robot_specs(specs: RobotSpec | Sequence[RobotSpec]) -> list[dict]:
    """Turn a robot list from a config into plain dicts ``{path, base_link, ee_link}``.

    Accepted entries: a built-in name (``"panda"``), a URDF path, or a mapping with ``path`` (or
    ``name``) and optional ``base_link`` / ``ee_link``. Relative URDF paths are made absolute
    (relative to the current directory) so that a saved config still points at the same file.

    Raises:
        ValueError: empty list, an entry of another type, or a mapping with unknown keys.
    """
    if isinstance(specs, str | Mapping):
        specs = [specs]
    if not isinstance(specs, Sequence) or len(specs) == 0:
        raise ValueError(f"robots must be a non-empty list of names or URDF paths, got {specs!r}")
    out = []
    for entry in specs:
        if isinstance(entry, str | Path):
            entry = {"path": str(entry)}
        elif isinstance(entry, Mapping):
            entry = dict(entry)
            check_options(f"robot entry {entry!r}", entry, _SPEC_KEYS)
            if ("path" in entry) == ("name" in entry):
                raise ValueError(f"robot entry {entry!r}: give exactly one of 'path' or 'name'")
            entry["path"] = str(entry.pop("name", None) or entry["path"])
        else:
            raise ValueError(
                f"robot entry {entry!r}: expected a name, a URDF path or a mapping with 'path'"
            )
        path = entry["path"]
        if path.lower().endswith((".urdf", ".xml")) or Path(path).expanduser().is_file():
            path = str(Path(path).expanduser().resolve())
        out.append(
            {"path": path, "base_link": entry.get("base_link"), "ee_link": entry.get("ee_link")}
        )
    return out


def load_robots(
    specs: RobotSpec | Sequence[RobotSpec], setting: str = "data.robots"
) -> list[Robot]:
    """Load every robot of a robot list (see :func:`normalize_robot_specs`); ``setting`` is
    the name error messages give the list.

    Raises:
        RobotError: an unknown name (the message lists the built-in robots) or a bad URDF.
    """
    robots = []
    for spec in normalize_robot_specs(specs):
        try:
            robots.append(load_robot(spec["path"], spec["base_link"], spec["ee_link"]))
        except RobotError as err:
            raise RobotError(f"{setting}: {err}") from None
    names = [r.name for r in robots]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"{setting}: robot(s) listed twice: {dupes}")
    return robots


def robot_fingerprint(robot: Robot) -> str:
    """A hex digest of everything about a robot that determines sampled problems: its name,
    chain ends, number of joints, float64 kinematic constants and joint limits."""
    h = hashlib.sha256()
    h.update(repr((robot.name, robot.base_link, robot.ee_link, robot.dof)).encode())
    for name in ("A_R", "A_t", "T_base_F0", "lower", "upper"):
        value = getattr(robot, name).detach().to("cpu", torch.float64).numpy()
        h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()
