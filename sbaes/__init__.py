"""sbaes: safe releasing regions learned from example simulations."""
__version__ = "0.1.0"
