"""``python -m ggik.solve robot=panda pose=[x,y,z,qw,qx,qy,qz]``: see :mod:`ggik.solve.cli`."""

from .cli import main

if __name__ == "__main__":
    main()
