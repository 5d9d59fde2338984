"""Cases a check had to leave undecided (the reference cannot tell which side of a bound ODT must be on),
counted by test. A check records each such case here, beside what it returns or asserts; conftest prints
the counts at the end of the run, so that no skipped case passes unseen."""
import collections
import os

_SKIPPED = collections.Counter()


def _current_test():
    # pytest sets this to "<node id> (<stage>)" while it runs a test, its setup and teardown.
    return os.environ.get("PYTEST_CURRENT_TEST", "outside a test").rsplit(" (", 1)[0]


def record(what, count=1):
    """Counts `count` cases of `what` (a phrase naming the check and the case) for the running test."""
    if count:
        _SKIPPED[(_current_test(), what)] += count


def skipped():
    """{(test node id, what): cases}, in the order first recorded."""
    return dict(_SKIPPED)
