"""``python -m coverage_opt`` is the same as the ``coverage-opt`` command."""

from coverage_opt.cli import entry

entry()
