"""Run a stage generator (yields shares of the work done, returns its value) to the end."""

from __future__ import annotations

from collections.abc import Generator


def run_stages(steps: Generator) -> tuple[list, object]:
    """(Every share ``steps`` yielded, in order; the value it returned)."""
    shares = []
    while True:
        try:
            shares.append(next(steps))
        except StopIteration as done:
            return shares, done.value
