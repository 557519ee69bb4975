"""Seeds for every random draw. One run seed; each consumer draws from its own named
stream, so that adding draws in one place does not shift another's numbers.

    rng = stream_rng(seed, "sensing.noise")            # one generator for a service
    rng = stream_rng(seed, "planner.goa", step)         # a fresh generator per step

A stream's generator is ``np.random.default_rng(np.random.SeedSequence(key))``, key =
[seed, crc32(stream), *extra] (each taken modulo 2^32). numpy's SeedSequence and its
PCG64 seeding cost some 70 us, most of it numpy's handling of a few 32-bit words; a
planner makes one generator per cycle. :func:`pcg64_words` computes SeedSequence's
``generate_state(4, uint64)`` (its entropy pool's hash mixing, numpy's
``bit_generator.pyx``) in plain integers, compiled (``shared/seeding_kernel.py``) in a
process that has numba loaded already (the cores': no import of it for the others), and
PCG64 is seeded from those words (the same state); ``tests/test_seeding.py`` checks
both against numpy.
"""
from __future__ import annotations

import sys
import zlib

import numpy as np
from numpy.random.bit_generator import ISpawnableSeedSequence

M32 = 0xFFFFFFFF
POOL = 4                                   # SeedSequence's pool_size (uint32 words)
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715


def _constants(init: int, mult: int, n: int) -> list[tuple[int, int]]:
    """(xor, multiplier) of the first n hash steps: the hash constant's sequence does not
    depend on the data (h ^= ... with h, then h *= mult and the value times the new h)."""
    out, h = [], init
    for _ in range(n):
        nxt = (h * mult) & M32
        out.append((h, nxt))
        h = nxt
    return out


_A = _constants(_INIT_A, _MULT_A, POOL + POOL * (POOL - 1))   # the key's first words
_B = _constants(_INIT_B, _MULT_B, 8)                         # generate_state's 8 words
_PAIRS = [(s, d) for s in range(POOL) for d in range(POOL) if s != d]


def pcg64_words(words: list[int]) -> list[int]:
    """``np.random.SeedSequence(words).generate_state(4, np.uint64)`` as Python ints, for
    ``words`` 32-bit unsigned ints (each one entropy word)."""
    n = len(words)
    A = _A if n <= POOL else _constants(_INIT_A, _MULT_A, POOL * (n + 2))
    pool = []
    for i in range(POOL):                                     # mix_entropy: hashmix each word
        x, y = A[i]
        v = (((words[i] if i < n else 0) ^ x) * y) & M32
        pool.append(v ^ (v >> 16))
    k = POOL
    for s, d in _PAIRS:                                       # every word into every other
        x, y = A[k]
        k += 1
        v = ((pool[s] ^ x) * y) & M32
        r = (_MIX_L * pool[d] - _MIX_R * (v ^ (v >> 16))) & M32
        pool[d] = r ^ (r >> 16)
    for s in range(POOL, n):                                  # words beyond the pool
        for d in range(POOL):
            x, y = A[k]
            k += 1
            v = ((words[s] ^ x) * y) & M32
            r = (_MIX_L * pool[d] - _MIX_R * (v ^ (v >> 16))) & M32
            pool[d] = r ^ (r >> 16)
    out = []
    for i, (x, y) in enumerate(_B):                           # generate_state: 8 uint32
        v = ((pool[i % POOL] ^ x) * y) & M32
        out.append(v ^ (v >> 16))
    return [out[2 * j] | (out[2 * j + 1] << 32) for j in range(4)]   # little-endian pairs


class _Seeded(ISpawnableSeedSequence):
    """The SeedSequence of ``key`` as PCG64 reads it: its 4 uint64 state words (computed
    by :func:`pcg64_words`); anything else asked of it (other words, spawning, its
    entropy) is the real SeedSequence's, made when first asked for."""

    def __init__(self, key: list[int]) -> None:
        self.key, self._seq = key, None

    def generate_state(self, n_words: int, dtype=np.uint32) -> np.ndarray:
        if n_words == 4 and np.dtype(dtype) == np.uint64:
            if "numba" in sys.modules:                        # compiled where numba is loaded
                from .seeding_kernel import pcg64_words as compiled
                return compiled(np.array(self.key, np.uint64))
            return np.array(pcg64_words(self.key), np.uint64)
        return self.sequence.generate_state(n_words, dtype)

    def spawn(self, n_children: int) -> list:
        return self.sequence.spawn(n_children)

    @property
    def sequence(self) -> np.random.SeedSequence:
        if self._seq is None:
            self._seq = np.random.SeedSequence(self.key)
        return self._seq

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("key", "_seq"):
            raise AttributeError(name)
        return getattr(self.sequence, name)


def stream_rng(seed: int, stream: str, *extra: int) -> np.random.Generator:
    """A numpy Generator determined by (seed, stream name, extra ints): the generator
    ``np.random.default_rng(np.random.SeedSequence(key))`` (module doc)."""
    key = [int(seed) & M32, zlib.crc32(stream.encode()), *(int(e) & M32 for e in extra)]
    return np.random.Generator(np.random.PCG64(_Seeded(key)))
