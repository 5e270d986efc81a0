"""``python -m ggik.evaluate ckpt=PATH``: see :mod:`ggik.evaluate.cli`."""

from .cli import main

if __name__ == "__main__":
    main()
