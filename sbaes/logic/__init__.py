"""The logic: clingo programs (``programs/*.lp``) and the Python glue around them."""
from pathlib import Path

PROGRAMS = Path(__file__).resolve().parent / "programs"
