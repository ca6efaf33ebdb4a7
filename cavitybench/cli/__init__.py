"""cli."""
from cavitybench.cli.app import main

__all__ = ["main"]
