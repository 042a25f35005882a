"""The simulator: the only sub-package that imports pybullet."""
