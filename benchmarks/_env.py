"""One environment variable set for a block of a benchmark, restored after it."""

from __future__ import annotations

import os
from contextlib import contextmanager


@contextmanager
def env(name: str, value: str | None):
    """Run the block with ``name`` set to ``value`` (None: unset), then restore what was there."""
    saved = os.environ.get(name)
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = saved
