"""Helper process for tests/test_faults.py: runs jobs in forked children, with slow file
writes, so that a test can kill them with SIGKILL in the middle of a write.

    python tests/_forks.py      # then one JSON job per line on stdin

The parent imports torch, Lightning and ggik once (seconds on a busy machine) and forks the
children of every job; each child is a real process, killed like any other. Jobs:

- ``{"train": [args...]}``: one child runs ``python -m ggik.train args...`` (``main()``).
- ``{"cache": {...}, "children": 2}``: that many children build the same problem-set caches
  at the same moments (:func:`build_caches`), as training processes of a multirun do in their
  DataModule's setup.

Lines on stdout:

    READY                     the parent is ready for a job
    HELLO <pid>               a child started
    START <step>              its training starts (at this global step)
    STEP <step>               a training step ended
    DUMP <step> <digest>      a checkpoint of this step is being written, with these weights
    WRITE <path>              a slow write into <path> starts
    CACHE <json>              a cache round's result (see build_caches)
    EXIT <pid> <status>       a child ended (exit code, or minus the signal)

Writes into files whose name contains ``.ckpt``, ``.json`` or ``.pt`` are flushed after every
4 KiB, with a pause of ``GGIK_TEST_WRITE_DELAY`` seconds (default 0.005) each, so that a kill
can land inside one (a 78 kB checkpoint of the smoke model takes about 0.1 s).
"""

from __future__ import annotations

import builtins
import hashlib
import io
import json
import os
import sys
import time
import warnings

WATCH = (".ckpt", ".json", ".pt")
CHUNK = 4096


def digest(state_dict) -> str:
    """sha256 of a state dict's keys and tensor bytes (in key order)."""
    h = hashlib.sha256()
    for key in sorted(state_dict):
        h.update(key.encode())
        h.update(state_dict[key].detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def problems_digest(problem_set) -> str:
    """sha256 of the q and T_goal of every robot of a ProblemSet."""
    h = hashlib.sha256()
    for problems in problem_set:
        h.update(problems.q.numpy().tobytes())
        h.update(problems.T_goal.numpy().tobytes())
    return h.hexdigest()


def _say(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


class _SlowFile:
    """A binary file whose writes trickle out (see the module docstring)."""

    def __init__(self, f, path: str, delay: float):
        self._f, self._path, self._delay = f, path, delay
        self._written = 0  # bytes so far: a pause after every CHUNK of them

    def write(self, data) -> int:
        if self._written == 0:
            _say(f"WRITE {self._path}")
        view = memoryview(data).cast("B")
        lo = 0
        while lo < len(view):
            room = CHUNK - self._written % CHUNK
            piece = view[lo : lo + room]
            self._f.write(piece)
            lo += len(piece)
            self._written += len(piece)
            if self._written % CHUNK == 0:
                self._f.flush()
                time.sleep(self._delay)
        return len(view)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._f.__exit__(*exc)

    def __getattr__(self, name):
        return getattr(self._f, name)


def _install_slow_writes(delay: float) -> None:
    real_open = builtins.open

    def watched(path, mode) -> bool:
        name = os.path.basename(str(path))
        return "b" in mode and any(c in mode for c in "wax+") and any(w in name for w in WATCH)

    def slow_open(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        if isinstance(file, int):  # os.fdopen(fd) and tempfile's files come here
            file = os.readlink(f"/proc/self/fd/{file}")
        return _SlowFile(f, str(file), delay) if watched(file, mode) else f

    builtins.open = io.open = slow_open


def _train(argv: list[str]) -> int:
    from lightning.pytorch.callbacks import Callback

    import ggik.train as entry
    import ggik.training.run as work

    class Probe(Callback):
        def on_train_start(self, trainer, pl_module):
            _say(f"START {trainer.global_step}")

        def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
            _say(f"STEP {trainer.global_step}")

        def on_save_checkpoint(self, trainer, pl_module, checkpoint):
            _say(f"DUMP {checkpoint['global_step']} {digest(checkpoint['state_dict'])}")

    make_callbacks = work._make_callbacks
    work._make_callbacks = lambda cfg, has_logger: make_callbacks(cfg, has_logger) + [Probe()]
    sys.argv = ["ggik.train", *argv]
    try:
        entry.main()
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    return 0


def build_caches(cfg: dict, index: int) -> int:
    """Rounds of ``ProblemSet(robots, per_robot, seed=0, split="val", cache_dir=cache_dir/rk)``.

    Round k starts at ``t0 + k * interval + delays[k][index]`` (wall clock, shared by the
    children of the job). Says ``CACHE {"index", "round", "generated", "warnings",
    "digest"}`` per round: how many robots' problems this child generated rather than read,
    the warnings (an unreadable cache file gives one) and a digest of what it got."""
    from pathlib import Path

    from ggik.data import ProblemSet, load_robots

    robots = load_robots(cfg["robots"])
    generated = []
    generate = ProblemSet._generate

    def counting(self, robot):
        generated.append(robot.name)
        return generate(self, robot)

    ProblemSet._generate = counting
    for k in range(cfg["rounds"]):
        start = cfg["t0"] + k * cfg["interval"] + cfg["delays"][k][index]
        time.sleep(max(0.0, start - time.time()))
        generated.clear()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            folder = Path(cfg["cache_dir"]) / f"r{k}"
            problem_set = ProblemSet(robots, cfg["per_robot"], 0, "val", folder)
        record = {
            "index": index,
            "round": k,
            "generated": len(generated),
            "warnings": [str(w.message) for w in caught],
            "digest": problems_digest(problem_set),
        }
        _say("CACHE " + json.dumps(record))
    return 0


def main() -> None:
    import lightning.pytorch  # noqa: F401  (imported once, before forking)
    import torch  # noqa: F401

    import ggik.data  # noqa: F401
    import ggik.train  # noqa: F401
    import ggik.training.module  # noqa: F401
    import ggik.training.run  # noqa: F401

    _say("READY")
    for line in sys.stdin:
        job = json.loads(line)
        if "cache" in job:
            job["cache"]["t0"] = time.time() + 0.2  # after the forks
        sys.stdout.flush()
        sys.stderr.flush()
        pids = []
        for index in range(int(job.get("children", 1))):
            pid = os.fork()
            if pid == 0:
                code = 1
                try:
                    _say(f"HELLO {os.getpid()}")
                    _install_slow_writes(float(os.environ.get("GGIK_TEST_WRITE_DELAY", "0.005")))
                    if "train" in job:
                        code = _train(job["train"])
                    else:
                        code = build_caches(job["cache"], index)
                finally:
                    sys.stdout.flush()
                    sys.stderr.flush()
                    os._exit(code)
            pids.append(pid)
        for pid in pids:
            _, status = os.waitpid(pid, 0)
            code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
            _say(f"EXIT {pid} {code}")


if __name__ == "__main__":
    main()
