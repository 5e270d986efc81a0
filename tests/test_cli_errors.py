"""The command-line table: bad values for ``python -m ggik.train``, ``ggik.solve`` and
``ggik.evaluate`` each end the command with a non-zero exit code and one clear line that names
the setting, never a traceback.

Every case runs in this process (the entry point's ``main()`` with ``sys.argv`` set, output
captured at the file-descriptor level, an uncaught ``SystemExit`` turned into its exit code
and message as the interpreter would); one case of ggik.train and one of ggik.solve also run
as real processes (``python -m``), one of ggik.evaluate as its console command
(``ggik-evaluate``, the function pyproject.toml names), and ``-m slow`` runs every case both
ways.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_solve import save_tiny_checkpoint

POSE = "pose=[0.4,0.1,0.5,0,1,0,0]"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """The files the cases name: a checkpoint (egnn), a corrupt one, bad pose files."""
    root = tmp_path_factory.mktemp("cli_files")
    out = {"ckpt": save_tiny_checkpoint(root / "egnn.ckpt")}
    out["corrupt"] = root / "corrupt.ckpt"
    out["corrupt"].write_bytes(b"PK\x03\x04 this is no checkpoint" * 20)
    out["garbage_npy"] = root / "poses.npy"
    out["garbage_npy"].write_bytes(b"\x93NUMPY garbage")
    out["binary_csv"] = root / "poses.csv"
    out["binary_csv"].write_bytes(b"\xff\xfe\x00\x81 not text\n")
    out["missing"] = root / "missing.ckpt"
    out["missing_poses"] = root / "missing.csv"
    return out


# (command, arguments, the setting the error line names, exit code[, more it must say]);
# {name} stands for files[name]
CASES = [
    ("train", ["data.robots=[panda,r2d2]"], "data.robots", 2, "kuka, lwa4d, lwa4p, panda, ur10"),
    ("train", ["arch=transformer"], "arch", 1),  # Hydra's message (the next lines list options)
    ("train", ["model.arch=transformer"], "model.arch", 2, "'egnn', 'gat', 'gcn', 'mpnn', 'sage'"),
    ("train", ["ckpt_path={missing}"], "ckpt_path", 2, "not found"),
    ("train", ["ckpt_path={corrupt}"], "ckpt_path", 2, "corrupt"),
    ("train", ["ckpt_path={ckpt}", "arch=sage"], "ckpt_path", 2, "arch='egnn'"),  # another arch
    ("train", ["init_from={missing}"], "init_from", 2, "not found"),
    ("train", ["init_from={corrupt}"], "init_from", 2, "corrupt"),
    ("train", ["init_from={ckpt}", "arch=gcn"], "init_from", 2, "arch='gcn'"),
    ("train", ["init_from={ckpt}", "ckpt_path={ckpt}"], "ckpt_path", 2, "not both"),
    ("train", ["threads=two"], "threads", 2),
    ("train", ["threads=0"], "threads", 2),
    ("train", ["max_consecutive_bad_steps=0"], "max_consecutive_bad_steps", 2),
    ("train", ["data.mixture=zipf"], "data.mixture", 2),
    ("train", ["optim.optimizer.name=lion"], "optim.optimizer.name", 2),
    ("train", ["optim.optimizer.lr=-1"], "optim.optimizer", 2),
    ("solve", ["robot=nosuchbot", POSE], "robot", 1, "unknown robot 'nosuchbot'"),
    ("solve", [], "pose", 1, "exactly one of"),
    ("solve", ["pose=[0.4,0,0.5]"], "pose", 1, "7 numbers"),
    ("solve", ["pose=[a,b,c,d,e,f,g]"], "pose", 1, "7 numbers"),
    ("solve", ["pose=[0.4,0,0.5,0,0,0,0]"], "pose", 1, "zero length"),
    ("solve", ["pose_file={missing_poses}"], "pose_file", 1, "does not exist"),
    ("solve", ["pose_file={garbage_npy}"], "pose_file", 1),
    ("solve", ["pose_file={binary_csv}"], "pose_file", 1, "cannot be read"),
    ("solve", ["ckpt={missing}", POSE], "ckpt", 1, "not found"),
    ("solve", ["ckpt={corrupt}", POSE], "ckpt", 1, "corrupt"),
    ("solve", ["num_samples=0", POSE], "num_samples", 1),
    ("solve", ["num_samples=many", POSE], "num_samples", 1),
    ("solve", ["k=64", POSE], "k", 1, "1..32"),
    ("solve", ["distinct=abc", POSE], "distinct", 1, "radians"),
    ("solve", ["distinct=-1", POSE], "distinct", 1, "> 0"),
    ("solve", ["device=tpu", POSE], "device", 1),
    ("evaluate", ["ckpt={missing}"], "ckpt", 1, "not found"),
    ("evaluate", ["ckpt={corrupt}"], "ckpt", 1, "corrupt"),
    ("evaluate", ["robots=[panda,r2d2]"], "robots", 1, "unknown robot 'r2d2'"),
    ("evaluate", ["num_problems=2"], "num_problems", 1, "fewer than the 5 robots"),
    ("evaluate", ["num_problems=lots"], "num_problems", 1),
    ("evaluate", ["num_samples=0", "num_problems=5"], "num_samples", 1),
    ("solve", ["seeding=smart", "refine=true", POSE], "seeding", 1, "mixed"),
    ("solve", ["learned=2", "refine=true", POSE], "learned", 1, "[0.0, 1.0]"),
    ("solve", ["fallback_rounds=-1", "refine=true", POSE], "fallback_rounds", 1, ">= 0"),
    ("solve", ["stop_at_k=maybe", "refine=true", POSE], "stop_at_k", 1),
    ("solve", ["batch_invariant=maybe", POSE], "batch_invariant", 1),
]
# real processes in the default suite: one case of ggik.train and one of ggik.solve (seconds each)
AS_PROCESS = {0, 16}
AS_SCRIPT = {32}  # ggik-evaluate ckpt=<missing>

# pyproject.toml's [project.scripts]: console command -> the function it calls
SCRIPTS = {
    "ggik-train": "ggik.train:main",
    "ggik-solve": "ggik.solve.cli:main",
    "ggik-evaluate": "ggik.evaluate.cli:main",
    "ggik-view": "ggik.view.cli:main",
}


def _args(command: str, args: list[str], files: dict, run_dir: Path) -> list[str]:
    args = [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    if command == "train":
        args = ["experiment=smoke", "trainer.enable_progress_bar=false", *args]
    elif not any(a.startswith("ckpt=") for a in args):
        args = [f"ckpt={files['ckpt']}", *args]
    if command == "evaluate":
        args = ["cache_dir=false", "progress=false", "device=cpu", *args]
    return [*args, f"hydra.run.dir={run_dir}"]


def _main(command: str):
    if command == "train":
        from ggik.train import main
    elif command == "solve":
        from ggik.solve.__main__ import main
    elif command == "view":
        from ggik.view.__main__ import main
    else:
        from ggik.evaluate.__main__ import main
    return main


def _in_process(command, args, capfd, monkeypatch) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", [f"ggik.{command}", *args])
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    capfd.readouterr()
    code = 0
    try:
        _main(command)()
    except SystemExit as exc:  # what the interpreter does with it
        if isinstance(exc.code, int) or exc.code is None:
            code = exc.code or 0
        else:
            print(exc.code, file=sys.stderr)
            code = 1
    out, err = capfd.readouterr()
    return code, out, err


def _process(command, args, cwd: Path, script: bool = False) -> tuple[int, str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("HYDRA_FULL_ERROR", None)
    env["GGIK_DATA_DIR"] = str(cwd / "data")
    if script:  # what the console script installed for ggik-<command> runs
        module, func = SCRIPTS[f"ggik-{command}"].split(":")
        code = f"import sys; from {module} import {func}; sys.argv[0] = 'ggik-{command}'; "
        start = [sys.executable, "-c", code + f"sys.exit({func}())"]
    else:
        start = [sys.executable, "-m", f"ggik.{command}"]
    p = subprocess.run(
        [*start, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return p.returncode, p.stdout, p.stderr


def _params():
    for i, (command, args, setting, code, *more) in enumerate(CASES):
        label = f"{command}-{'-'.join(args)}"[:60]
        case = (command, args, setting, code, more[0] if more else None)
        yield pytest.param(*case, "in-process", id=f"{label}-in")
        marks = () if i in AS_PROCESS else (pytest.mark.slow,)
        yield pytest.param(*case, "process", id=f"{label}-proc", marks=marks)
        marks = () if i in AS_SCRIPT else (pytest.mark.slow,)
        yield pytest.param(*case, "script", id=f"{label}-script", marks=marks)


@pytest.mark.parametrize("command, args, setting, code, says, how", list(_params()))
def test_bad_command_line_values(
    command, args, setting, code, says, how, files, tmp_path, capfd, monkeypatch
):
    argv = _args(command, args, files, tmp_path / "run")
    if how in ("process", "script"):
        got, out, err = _process(command, argv, tmp_path, script=how == "script")
    else:
        monkeypatch.setenv("GGIK_DATA_DIR", str(tmp_path / "data"))
        got, out, err = _in_process(command, argv, capfd, monkeypatch)
    assert got == code, f"exit code {got}\n{out[-2000:]}\n{err[-2000:]}"
    assert "Traceback" not in out + err, err[-3000:]
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, f"no error message; stdout: {out[-2000:]}"
    named = re.search(rf"(?<![\w./]){re.escape(setting)}(?!\w)", lines[0])  # not in a path
    assert named, f"the error line does not name {setting}: {lines[0]!r}"
    assert says is None or says in lines[0], f"{says!r} not in {lines[0]!r}"
    if os.environ.get("GGIK_SHOW_CLI_ERRORS"):
        print(f"\n{command} {' '.join(args)} -> {got}: {lines[0]}", file=sys.__stderr__)


def test_console_scripts_are_the_python_m_commands():
    """pyproject.toml's [project.scripts] name the same main() as ``python -m ggik.<command>``."""
    import importlib
    import re

    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    section = text.split("[project.scripts]", 1)[1].split("\n[", 1)[0]
    declared = dict(re.findall(r'^([\w-]+)\s*=\s*"([\w.:]+)"', section, flags=re.M))
    assert declared == SCRIPTS
    for script, target in SCRIPTS.items():
        module, func = target.split(":")
        entry = getattr(importlib.import_module(module), func)
        assert entry is _main(script.removeprefix("ggik-")), script
