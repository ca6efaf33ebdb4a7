"""cavitybench's built-in solver plugins, one subpackage each.

Each registers through the entry-point group ``cavitybench.solvers`` (see pyproject.toml), exactly
as a third-party package would; a plugin never imports another plugin.
"""
