"""``python -m coverage_opt`` is the same as the ``coverage-opt`` command."""

from coverage_opt.cli import entry

# guarded: the live planner's goal worker is a spawned process, which imports this
# module again (as __mp_main__) and must not run the command a second time
if __name__ == "__main__":
    entry()
