"""The one base class of every error ood-bench raises for bad input or a missing prerequisite.

Each subsystem raises a subclass (``SuiteError``, ``AssetError``, ``PolicyError``, ``RecordsError``, ...) with
a one-line message that says what is wrong and, where there is one, the command that fixes it. The CLI
prints that line and exits with status 2; anything else is a bug and exits 1. The module imports nothing,
so that ``ood_bench.policies`` can use it in a policy-only environment.
"""


class OodBenchError(Exception):
    """Bad input or a missing prerequisite; ``str(error)`` is one line meant for the user."""

    def __str__(self) -> str:  # KeyError subclasses would print the repr of their argument
        return str(self.args[0]) if self.args else type(self).__name__


class UsageError(OodBenchError, ValueError):
    """An argument out of range or inconsistent with another (e.g. ``--limit 0``)."""


class DataError(OodBenchError):
    """A data file of the package (``scenes/``, ``policies/``, ``assets/``, ``results/paper/``) is missing or malformed."""


def lookup(table, key, error: type[OodBenchError], what: str):
    """``table[key]``, or ``error`` saying the ``what`` is unknown and naming the known ones."""
    try:
        return table[key]
    except KeyError:
        raise error(f"unknown {what} {key!r}; known: {', '.join(table)}") from None
