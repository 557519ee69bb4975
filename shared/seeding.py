"""Seeds for every random draw. One run seed; each consumer draws from its own named
stream, so that adding draws in one place does not shift another's numbers.

    rng = stream_rng(seed, "sensing.noise")            # one generator for a service
    rng = stream_rng(seed, "planner.goa", step)         # a fresh generator per step
"""
from __future__ import annotations

import zlib

import numpy as np


def stream_rng(seed: int, stream: str, *extra: int) -> np.random.Generator:
    """A numpy Generator determined by (seed, stream name, extra ints)."""
    key = [int(seed) & 0xFFFFFFFF, zlib.crc32(stream.encode()), *(int(e) & 0xFFFFFFFF for e in extra)]
    return np.random.default_rng(np.random.SeedSequence(key))
