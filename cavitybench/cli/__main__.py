"""``python -m cavitybench.cli``: the command line."""
from cavitybench.cli import main

main()
