"""Packaging hook: ship the top-level Hydra configs (conf/) inside the package as ggik/conf.

All metadata lives in pyproject.toml. A regular (non-editable) build copies conf/ next to the
modules so `python -m ggik.train` finds its configs after `pip install .`; an editable install
reads conf/ of the checkout directly (see ggik._cli.config_dir).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithConf(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        src = Path(__file__).resolve().parent / "conf"
        dst = Path(self.build_lib) / "ggik" / "conf"
        shutil.copytree(src, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.pyc"))


setup(cmdclass={"build_py": BuildPyWithConf})
