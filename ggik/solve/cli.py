"""``python -m ggik.solve`` (or ``ggik-solve``): solve one pose or a file of poses and print
the solutions (config: ``conf/solve.yaml``). :func:`run` does the work; a bad setting, file,
goal or checkpoint ends the command with one line and exit code 1."""

from __future__ import annotations

import csv
import logging
import time
from pathlib import Path

import numpy as np
import torch

from .._cli import hydra_output_dir, int_setting, pick_device, run_command
from ..metrics import M_TO_MM, RAD_TO_DEG
from ._goals import GoalError, pose_from_xyz_quat
from .seeding import DEFAULT_SEEDING, resolve_seeding
from .solution import IKSolution

__all__ = ["run", "main", "load_poses", "write_solutions", "format_solutions", "load_solver"]

log = logging.getLogger("ggik.solve")


def load_poses(path: str | Path) -> torch.Tensor:
    """Goal poses from a file, as (B, 4, 4) float64.

    Formats: ``.npy`` with shape (7,), (B, 7), (4, 4) or (B, 4, 4); ``.csv``/``.txt`` with one
    pose per row, 7 numbers ``x, y, z, qw, qx, qy, qz`` or 16 numbers (a row-major 4×4), an
    optional header row.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise GoalError(f"pose_file {str(path)!r} {what}")
    try:
        return _read_poses(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise GoalError(f"pose_file {str(path)!r} cannot be read: {exc}") from None


def _read_poses(path: Path) -> torch.Tensor:
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise GoalError(f"pose_file {str(path)!r} is not a readable .npy file: {exc}") from None
    elif path.suffix.lower() in (".csv", ".txt"):
        rows = []
        with open(path, newline="") as f:
            for i, row in enumerate(csv.reader(f)):
                cells = [c.strip() for c in row if c.strip()]
                if not cells or cells[0].startswith("#"):
                    continue
                try:
                    rows.append([float(c) for c in cells])
                except ValueError:
                    if rows or i > 0:
                        raise GoalError(f"{path}:{i + 1}: not a row of numbers: {row}") from None
                    continue  # a header
        widths = {len(r) for r in rows}
        if not rows or len(widths) != 1 or widths.pop() not in (7, 16):
            raise GoalError(
                f"pose_file {str(path)!r}: every row needs 7 numbers [x, y, z, qw, qx, qy, qz] "
                "or 16 (a row-major 4x4 transform)"
            )
        arr = np.asarray(rows, dtype=np.float64)
        if arr.shape[1] == 16:
            arr = arr.reshape(-1, 4, 4)
    else:
        raise GoalError(f"pose_file {str(path)!r}: use a .npy, .csv or .txt file")
    arr = np.asarray(arr, dtype=np.float64)
    if arr.shape[-1:] == (7,) and arr.ndim in (1, 2):
        return pose_from_xyz_quat(arr.reshape(-1, 7))
    if arr.shape[-2:] == (4, 4) and arr.ndim in (2, 3):
        return torch.from_numpy(arr.reshape(-1, 4, 4).copy())
    raise GoalError(
        f"pose_file {str(path)!r} holds shape {arr.shape}; expected (B, 7) poses "
        "[x, y, z, qw, qx, qy, qz] or (B, 4, 4) transforms"
    )


def _fmt_q(q: np.ndarray) -> str:
    return "[" + " ".join(f"{v:+.4f}" for v in q) + "]"


def format_solutions(sol: IKSolution, T_goal: torch.Tensor, show: int = 5, goals: int = 10) -> str:
    """A readable table: per goal the ``show`` best solutions with their errors."""
    sol, T_goal = sol.as_batched(), T_goal.reshape(-1, 4, 4)
    tol_mm, tol_deg = sol.tolerance
    lines = []
    q = sol.q.detach().cpu().double().numpy()
    pos = sol.position_error_mm.detach().cpu().double().numpy()
    rot = sol.rotation_error_deg.detach().cpu().double().numpy()
    ok = sol.success.cpu().numpy()
    lim = sol.within_limits.cpu().numpy()
    for b in range(min(goals, sol.num_goals)):
        t = T_goal[b, :3, 3].tolist()
        lines.append(
            f"goal {b}: position [{t[0]:+.4f} {t[1]:+.4f} {t[2]:+.4f}] m  -  "
            f"{int(ok[b].sum())}/{sol.num_solutions} within {tol_mm:g} mm / {tol_deg:g} deg"
        )
        header = f"  {'rank':>4} {'pos_mm':>10} {'rot_deg':>9} {'ok':>3} {'limits':>6}  q (rad)"
        lines.append(header)
        for s in range(min(show, sol.num_solutions)):
            lines.append(
                f"  {s:>4} {pos[b, s]:>10.4f} {rot[b, s]:>9.4f} {'yes' if ok[b, s] else 'no':>3} "
                f"{'in' if lim[b, s] else 'OUT':>6}  {_fmt_q(q[b, s])}"
            )
    if sol.num_goals > goals:
        lines.append(f"... {sol.num_goals - goals} more goals (write them all with out=FILE)")
    return "\n".join(lines)


def write_solutions(path: Path, sol: IKSolution, T_goal: torch.Tensor, joint_names) -> None:
    """Write every solution to ``.csv`` (one row per solution) or ``.npz`` (arrays, with the
    leading goal dimension also for one goal)."""
    sol, T_goal = sol.as_batched().cpu(), T_goal.reshape(-1, 4, 4)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        np.savez(
            path,
            q=sol.q.double().numpy(),
            position_error_m=sol.position_error.double().numpy(),
            rotation_error_rad=sol.rotation_error.double().numpy(),
            success=sol.success.numpy(),
            within_limits=sol.within_limits.numpy(),
            T_ee=sol.T_ee.double().numpy(),
            T_goal=T_goal.double().cpu().numpy(),
            joint_names=np.asarray(joint_names),
            tolerance_mm_deg=np.asarray(sol.tolerance),
            refined=np.asarray(sol.refined),
        )
        return
    if suffix != ".csv":
        raise ValueError(f"out={str(path)!r}: use a .csv or .npz file")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["goal", "rank", "success", "position_error_mm", "rotation_error_deg", "within_limits"]
            + list(joint_names)
        )
        pos = (sol.position_error.double() * M_TO_MM).numpy()
        rot = (sol.rotation_error.double() * RAD_TO_DEG).numpy()
        q = sol.q.double().numpy()
        for b in range(sol.num_goals):
            for s in range(sol.num_solutions):
                w.writerow(
                    [b, s, int(sol.success[b, s]), f"{pos[b, s]:.6f}", f"{rot[b, s]:.6f}"]
                    + [int(sol.within_limits[b, s])]
                    + [f"{v:.9f}" for v in q[b, s]]
                )


def _goals_from_cfg(cfg) -> torch.Tensor:
    pose, pose_file = cfg.get("pose"), cfg.get("pose_file")
    if (pose is None) == (pose_file is None):
        raise GoalError(
            "give exactly one of pose=[x,y,z,qw,qx,qy,qz] (metres, base frame) or pose_file=PATH"
        )
    if pose_file is not None:
        return load_poses(pose_file)
    values = list(pose) if not isinstance(pose, str) else pose
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise GoalError(f"pose={pose!r}: expected 7 numbers [x,y,z,qw,qx,qy,qz]") from None
    if arr.shape == (16,):
        return torch.from_numpy(arr.reshape(1, 4, 4).copy())
    try:
        return pose_from_xyz_quat(arr.reshape(-1, 7) if arr.size % 7 == 0 else arr)
    except GoalError as err:
        raise GoalError(f"pose={arr.tolist()}: {err}") from None


def load_solver(ckpt, device: torch.device, pretrained: str | None = None):
    """A solver from ``ckpt`` (a path), or the shipped model ``pretrained`` (a name of
    :data:`ggik.solve.solver.PRETRAINED`; None: the default) when ``ckpt`` is None."""
    from ..models.checkpoint import CheckpointError
    from .solver import DEFAULT_PRETRAINED, IKSolver

    if ckpt not in (None, "", "pretrained") and pretrained is not None:
        raise CheckpointError(
            f"give ckpt= (a file) or pretrained= (a shipped model), not both: got "
            f"ckpt={ckpt!r} and pretrained={pretrained!r}"
        )
    setting = "ckpt" if pretrained is None else "pretrained"
    try:
        if ckpt in (None, "", "pretrained"):
            name = pretrained or DEFAULT_PRETRAINED
            return IKSolver.pretrained(name, map_location=device), f"pretrained {name}"
        return IKSolver.from_checkpoint(ckpt, map_location=device), str(ckpt)
    except CheckpointError as err:
        raise CheckpointError(f"{setting}: {err}") from None


def run(cfg, output_dir: Path | None = None) -> IKSolution:
    """The work of ``python -m ggik.solve`` (testable without Hydra): load the robot, the goals
    and the solver, solve, print the table and write ``out``.

    Args:
        cfg: the composed ``conf/solve.yaml``.
        output_dir: where a relative ``out=`` goes (None: the Hydra run directory, or the
            working directory outside a Hydra run).
    """
    from ..robots import RobotError, load_robot

    device = pick_device(cfg.device)
    try:
        robot = load_robot(cfg.robot, cfg.get("base_link"), cfg.get("ee_link"))
    except RobotError as err:
        raise RobotError(f"robot: {err}") from None
    T_goal = _goals_from_cfg(cfg)
    # checked before the model loads; the solver checks the rest
    seeding = resolve_seeding(
        cfg.get("seeding", DEFAULT_SEEDING), cfg.get("learned"), cfg.get("fallback_rounds")
    )
    solver, source = load_solver(cfg.get("ckpt"), device, cfg.get("pretrained"))
    generator = torch.Generator(device=solver.device).manual_seed(int_setting(cfg, "seed"))
    start = time.perf_counter()
    sol = solver.solve(  # the solver checks num_samples, k, distinct, stop_at_k, batch_invariant
        robot,
        T_goal,
        num_samples=cfg.get("num_samples"),
        k=cfg.get("k"),
        refine=bool(cfg.refine),
        generator=generator,
        distinct=cfg.get("distinct"),
        seeding=seeding,
        stop_at_k=cfg.get("stop_at_k", True),
        batch_invariant=cfg.get("batch_invariant", False),
    )
    if solver.device.type == "cuda":
        torch.cuda.synchronize(solver.device)
    elapsed = time.perf_counter() - start
    print(
        f"ggik.solve: robot {robot.name} ({robot.dof} joints), {sol.num_goals} goal(s), "
        f"{cfg.num_samples} samples each"
        f"{f' + refinement, seeding {seeding}' if cfg.refine else ''}, model "
        f"{source} on {solver.device}: {elapsed:.3f} s"
    )
    print(format_solutions(sol, T_goal, show=int_setting(cfg, "show")))
    print(
        f"success: {int(sol.any_success.sum())}/{sol.num_goals} goals solved within "
        f"{sol.tolerance[0]:g} mm / {sol.tolerance[1]:g} deg; best position error "
        f"median {float(sol.position_error_mm[:, 0].double().median()):.3f} mm"
    )
    out = cfg.get("out")
    if out:
        out = Path(out).expanduser()
        output_dir = output_dir if output_dir is not None else hydra_output_dir()
        if not out.is_absolute() and output_dir is not None:
            out = Path(output_dir) / out
        write_solutions(out, sol, T_goal, robot.joint_names)
        print(f"wrote {out}")
    return sol


def main() -> None:
    """Console entry point (Hydra CLI)."""
    run_command("solve", "solve", run, lambda: {ValueError: 1, FileNotFoundError: 1})
