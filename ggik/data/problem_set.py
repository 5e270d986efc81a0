"""Fixed, seeded problem sets (validation, test) cached on disk, one file per robot."""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import torch

from .._io import atomic_write
from ..robots import Robot
from .problems import build_graphs, make_generator, sample_problems
from .specs import robot_fingerprint

__all__ = ["ProblemSet", "RobotProblems", "default_cache_dir", "FORMAT_VERSION"]

# Bump when the content or layout of a cache file changes: old files are then never read.
FORMAT_VERSION = 1


def default_cache_dir() -> Path:
    """Where problem sets are cached: ``$GGIK_DATA_DIR/cache`` if set, else ``data/cache`` of the
    source checkout when ggik runs from one, else ``~/.cache/ggik``."""
    env = os.environ.get("GGIK_DATA_DIR")
    if env:
        return Path(env).expanduser() / "cache"
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "data").is_dir():
        return checkout / "data" / "cache"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "ggik"


class RobotProblems:
    """The problems of one robot in a :class:`ProblemSet`.

    Attributes:
        robot: the :class:`~ggik.Robot`.
        q: (n, dof) float64 joint angles, uniform within the limits.
        T_goal: (n, 4, 4) float64 goals FK(q) in the robot's base frame.
        path: the cache file it was read from or written to (None without a cache).
    """

    def __init__(self, robot: Robot, q: torch.Tensor, T_goal: torch.Tensor, path: Path | None):
        self.robot, self.q, self.T_goal, self.path = robot, q, T_goal, path

    def __len__(self) -> int:
        return self.q.shape[0]

    def __iter__(self):
        # unpacking: robot, q, T_goal = problems
        return iter((self.robot, self.q, self.T_goal))

    def __repr__(self) -> str:
        return f"RobotProblems(robot={self.robot.name!r}, n={len(self)})"


class ProblemSet:
    """A fixed set of IK problems: ``num_per_robot`` (q, FK(q)) pairs for each robot.

    The problems of a robot depend only on ``(seed, split, the robot's kinematics,
    num_per_robot)``, not on the other robots of the list, and are cached in
    ``cache_dir/<split>-<robot>-<key>.pt`` where ``key`` hashes all of these plus
    :data:`FORMAT_VERSION`. Files are written to a temporary file and renamed into place, so a
    reader never sees half a file; a file that cannot be read or does not match its key is
    regenerated with a warning.

    Args:
        robots: the robots.
        num_per_robot: problems per robot.
        seed: base seed.
        split: a name that makes sets with the same seed differ ("val", "test", ...).
        cache_dir: directory for cache files; None → :func:`default_cache_dir`; False → no
            caching (generate in memory).
    """

    def __init__(
        self,
        robots: Sequence[Robot],
        num_per_robot: int,
        seed: int = 0,
        split: str = "val",
        cache_dir: str | Path | None | bool = None,
    ):
        if num_per_robot < 1:
            raise ValueError(f"num_per_robot must be >= 1, got {num_per_robot}")
        if cache_dir is None or cache_dir is True:
            cache_dir = default_cache_dir()
        self.cache_dir = Path(cache_dir) if cache_dir is not False else None
        self.num_per_robot, self.seed, self.split = int(num_per_robot), int(seed), str(split)
        self.problems = [self._load_or_make(robot) for robot in robots]

    # -- keys and files ---------------------------------------------------------------------

    def key(self, robot: Robot) -> str:
        """Hex digest of everything that determines the problems of ``robot``."""
        content = {
            "format": FORMAT_VERSION,
            "robot": robot_fingerprint(robot),
            "num_per_robot": self.num_per_robot,
            "seed": self.seed,
            "split": self.split,
        }
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()

    def path(self, robot: Robot) -> Path | None:
        if self.cache_dir is None:
            return None
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in robot.name)
        return self.cache_dir / f"{self.split}-{safe}-{self.key(robot)[:20]}.pt"

    def _generate(self, robot: Robot) -> tuple[torch.Tensor, torch.Tensor]:
        generator = make_generator(self.seed, self.split, robot_fingerprint(robot))
        return sample_problems(robot, self.num_per_robot, generator, dtype=torch.float64)

    def _load_or_make(self, robot: Robot) -> RobotProblems:
        path = self.path(robot)
        if path is not None and path.is_file():
            loaded = self._read(path, robot)
            if loaded is not None:
                return RobotProblems(robot, *loaded, path)
        q, T_goal = self._generate(robot)
        if path is not None:
            _atomic_save({"key": self.key(robot), "q": q, "T_goal": T_goal}, path)
        return RobotProblems(robot, q, T_goal, path)

    def _read(self, path: Path, robot: Robot):
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
            if data["key"] != self.key(robot):
                raise ValueError("key mismatch")
            q, T_goal = data["q"], data["T_goal"]
            expected_q, expected_T = (self.num_per_robot, robot.dof), (self.num_per_robot, 4, 4)
            if tuple(q.shape) != expected_q or tuple(T_goal.shape) != expected_T:
                raise ValueError("shape mismatch")
            if q.dtype != torch.float64 or T_goal.dtype != torch.float64:
                raise ValueError("dtype mismatch")
            return q, T_goal
        except Exception as err:  # any unreadable file is regenerated, whatever the cause
            warnings.warn(
                f"problem cache {path} is unreadable ({type(err).__name__}: {err}); regenerating",
                stacklevel=3,
            )
            return None

    # -- access -----------------------------------------------------------------------------

    @property
    def robots(self) -> list[Robot]:
        return [p.robot for p in self.problems]

    def __len__(self) -> int:
        return sum(len(p) for p in self.problems)

    def __iter__(self):
        return iter(self.problems)

    def __getitem__(self, i: int) -> RobotProblems:
        return self.problems[i]

    def batches(self, batch_size: int, dtype: torch.dtype = torch.float32):
        """Single-robot batches of the set, in order.

        Yields:
            dicts with ``full``/``partial`` Batches (``dtype``), ``q`` (B, dof) and
            ``T_goal`` (B, 4, 4) float64, ``robot`` (the Robot) and ``robot_index``.
        """
        for index, problems in enumerate(self.problems):
            for lo in range(0, len(problems), batch_size):
                q = problems.q[lo : lo + batch_size]
                full, partial = build_graphs([problems.robot], [q.to(dtype)])
                yield {
                    "full": full,
                    "partial": partial,
                    "q": q,
                    "T_goal": problems.T_goal[lo : lo + batch_size],
                    "robot": problems.robot,
                    "robot_index": index,
                }

    def __repr__(self) -> str:
        inner = ", ".join(f"{p.robot.name}: {len(p)}" for p in self.problems)
        return f"ProblemSet(split={self.split!r}, seed={self.seed}, {{{inner}}})"


def _atomic_save(obj, path: Path) -> None:
    """torch.save to a temporary file in the same directory, then rename over ``path``."""
    atomic_write(path, lambda f: torch.save(obj, f))
