"""Fresh seeded generators without the cost of seeding one.

``np.random.default_rng(seed)`` hashes its seed through a ``SeedSequence``
each time (tens of microseconds, a noticeable part of a plan). A plan
seeds the same few generators every time (``config.seed``, ``[seed, K]``),
so :func:`fresh_rng` keeps one generator per seed and thread and sets it
back to its initial state on each call: the same draws as a new one.
"""

from __future__ import annotations

import threading

import numpy as np

# Seeds kept per thread before the cache starts again.
_MAX_SEEDS = 64
_local = threading.local()


def fresh_rng(seed: int | tuple[int, ...]) -> np.random.Generator:
    """A generator in the state of ``np.random.default_rng(seed)`` (a tuple
    seeds as the list of its integers). It is this thread's for the seed
    until the next call with the same seed, which starts it again."""
    cache: dict = _local.__dict__.setdefault("generators", {})
    entry = cache.get(seed)
    if entry is None:
        if len(cache) >= _MAX_SEEDS:
            cache.clear()
        generator = np.random.default_rng(list(seed) if isinstance(seed, tuple) else seed)
        entry = cache[seed] = (generator, generator.bit_generator.state)
    generator, state = entry
    generator.bit_generator.state = state
    return generator
