"""Reading a serial revolute chain out of a URDF file (kinematics only, no meshes)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["RobotError", "ChainJoint", "Chain", "read_chain", "chain_to_dict", "chain_from_dict"]

_REVOLUTE = ("revolute", "continuous")


class RobotError(ValueError):
    """A robot description that ggik cannot use (the message says why)."""


@dataclass(frozen=True)
class ChainJoint:
    """One revolute joint of the chain.

    ``T_prev_joint`` is the fixed transform from the previous joint's (rotated) frame, or from
    ``base_link`` for the first joint, to this joint's frame at zero angle, with every fixed joint
    in between folded in. ``axis`` is the unit rotation axis in the joint frame.
    """

    name: str
    T_prev_joint: np.ndarray  # (4, 4) float64
    axis: np.ndarray  # (3,) float64, unit
    lower: float
    upper: float


@dataclass(frozen=True)
class Chain:
    name: str
    base_link: str
    ee_link: str
    joints: tuple[ChainJoint, ...]
    T_last_ee: np.ndarray  # (4, 4): last joint's rotated frame (or base) to ee_link


def _load_urdf(path: Path):
    import xml.etree.ElementTree as ET

    import yourdfpy

    if not path.is_file():
        what = "is a directory, not a URDF file" if path.is_dir() else "not found"
        raise RobotError(f"URDF file {what}: {path}")
    # Check the XML ourselves first: yourdfpy's errors for a broken file are obscure.
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"URDF file {path} is not well-formed XML: {exc}") from None
    except OSError as exc:
        raise RobotError(f"cannot read URDF file {path}: {exc}") from None
    if root.tag != "robot":
        raise RobotError(f"{path} is not a URDF file: root element <{root.tag}>, expected <robot>")
    # yourdfpy logs a warning per unknown attribute (dynamics, gazebo tags); they are harmless.
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        return yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            build_collision_scene_graph=False,
        )
    except Exception as exc:  # yourdfpy raises many types for bad attribute values
        raise RobotError(f"cannot read URDF file {path}: {type(exc).__name__}: {exc}") from None
    finally:
        logger.setLevel(level)


def read_chain(path: str | Path, base_link: str | None = None, ee_link: str | None = None) -> Chain:
    """Extract the revolute chain ``base_link`` -> ``ee_link`` from a URDF file.

    ``base_link`` defaults to the tree's root and ``ee_link`` to its only leaf; where either is
    ambiguous the error lists the candidates. Fixed joints are folded into the transforms;
    prismatic, floating and planar joints, and mimic joints inside the chain, are rejected.
    """
    path = Path(path)
    urdf = _load_urdf(path)
    robot = urdf.robot
    links = [link.name for link in robot.links]
    if not links:
        raise RobotError(f"URDF file {path} has no links")
    link_set = set(links)
    joint_of_child = {}
    children: dict[str, list] = {name: [] for name in links}
    for joint in robot.joints:
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in link_set:
                raise RobotError(f"joint {joint.name!r} in {path} has unknown {role} link {link!r}")
        if joint.child in joint_of_child:
            raise RobotError(f"link {joint.child!r} has two parent joints in {path}")
        joint_of_child[joint.child] = joint
        children[joint.parent].append(joint.child)

    if base_link is None:
        roots = [name for name in links if name not in joint_of_child]
        if len(roots) != 1:
            problem = (
                "no root link (the joints form a cycle)" if not roots else "several root links"
            )
            raise RobotError(f"{path} has {problem} {roots}; pass base_link=")
        base_link = roots[0]
    elif base_link not in link_set:
        raise RobotError(f"base_link {base_link!r} is not a link of {path}; links: {links}")

    below: list[str] = []  # base_link's subtree, depth first
    seen = set()
    stack = [base_link]
    while stack:
        link = stack.pop()
        if link in seen:  # only possible in a cyclic (invalid) file
            raise RobotError(f"the joints of {path} form a cycle through link {link!r}")
        seen.add(link)
        below.append(link)
        stack.extend(children[link])
    if ee_link is None:
        leaves = [name for name in below if not children[name]]
        if len(leaves) != 1:
            raise RobotError(
                f"the end effector below {base_link!r} in {path} is ambiguous; "
                f"pass ee_link= (candidate leaf links: {sorted(leaves)})"
            )
        ee_link = leaves[0]
    elif ee_link not in link_set:
        raise RobotError(f"ee_link {ee_link!r} is not a link of {path}; links: {links}")
    elif ee_link not in below:
        raise RobotError(f"ee_link {ee_link!r} is not below base_link {base_link!r} in {path}")
    if ee_link == base_link:
        raise RobotError(f"ee_link and base_link are the same link {ee_link!r}")

    path_joints = []
    link = ee_link
    while link != base_link:
        joint = joint_of_child[link]
        path_joints.append(joint)
        link = joint.parent
    path_joints.reverse()

    joints: list[ChainJoint] = []
    T_acc = np.eye(4)
    for joint in path_joints:
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)
        if not np.isfinite(origin).all():
            raise RobotError(f"joint {joint.name!r} in {path} has a non-finite origin")
        if joint.type == "fixed":
            T_acc = T_acc @ origin
            continue
        if joint.type not in _REVOLUTE:
            raise RobotError(
                f"joint {joint.name!r} between {base_link!r} and {ee_link!r} is {joint.type}; "
                "ggik handles chains of revolute (and continuous) joints only"
            )
        if getattr(joint, "mimic", None) is not None:
            raise RobotError(
                f"joint {joint.name!r} mimics {joint.mimic.joint!r}; mimic joints inside the "
                "chain are not supported"
            )
        axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm < 1e-12:
            raise RobotError(f"joint {joint.name!r} has a zero rotation axis")
        lower, upper = -math.pi, math.pi
        if joint.type == "revolute" and joint.limit is not None:
            if joint.limit.lower is not None and joint.limit.upper is not None:
                lower, upper = float(joint.limit.lower), float(joint.limit.upper)
        if not lower < upper:
            raise RobotError(f"joint {joint.name!r} has empty limits [{lower}, {upper}]")
        joints.append(ChainJoint(joint.name, T_acc @ origin, axis / norm, lower, upper))
        T_acc = np.eye(4)
    if not joints:
        raise RobotError(f"no revolute joint between {base_link!r} and {ee_link!r} in {path}")
    return Chain(
        name=robot.name or path.stem,
        base_link=base_link,
        ee_link=ee_link,
        joints=tuple(joints),
        T_last_ee=T_acc,
    )


def chain_to_dict(chain: Chain) -> dict:
    """``chain`` as plain JSON values (floats round-trip exactly through ``json``)."""
    return {
        "name": chain.name,
        "base_link": chain.base_link,
        "ee_link": chain.ee_link,
        "joints": [
            {
                "name": j.name,
                "T_prev_joint": j.T_prev_joint.tolist(),
                "axis": j.axis.tolist(),
                "lower": j.lower,
                "upper": j.upper,
            }
            for j in chain.joints
        ],
        "T_last_ee": chain.T_last_ee.tolist(),
    }


def chain_from_dict(d: dict) -> Chain:
    """The :class:`Chain` that :func:`chain_to_dict` wrote."""
    joints = tuple(
        ChainJoint(
            j["name"],
            np.array(j["T_prev_joint"], dtype=np.float64),
            np.array(j["axis"], dtype=np.float64),
            float(j["lower"]),
            float(j["upper"]),
        )
        for j in d["joints"]
    )
    return Chain(d["name"], d["base_link"], d["ee_link"], joints,
                 np.array(d["T_last_ee"], dtype=np.float64))  # fmt: skip
