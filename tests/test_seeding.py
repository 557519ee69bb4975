"""shared.seeding: the streams' generators are numpy's SeedSequence generators, the same
state and draws, by the plain-integer mixing and by its compiled form."""
from __future__ import annotations

import pickle
import zlib

import numpy as np
import pytest

from shared import seeding
from shared.seeding import pcg64_words, stream_rng
from shared.seeding_kernel import pcg64_words as compiled_words


def numpy_rng(seed, stream, *extra):
    key = [int(seed) & 0xFFFFFFFF, zlib.crc32(stream.encode()), *(int(e) & 0xFFFFFFFF for e in extra)]
    return np.random.default_rng(np.random.SeedSequence(key))


def _keys(n_keys: int):
    rng = np.random.default_rng(7)
    for n in range(0, 9):                               # shorter and longer than the pool
        yield [int(w) for w in rng.integers(0, 2**32, n)]
        yield [0] * n
        yield [0xFFFFFFFF] * n
        for _ in range(n_keys):
            yield [int(w) for w in rng.integers(0, 2**32, n)]


def test_words_are_seedsequence_state():
    for key in _keys(60):
        want = [int(w) for w in np.random.SeedSequence(key).generate_state(4, np.uint64)]
        assert pcg64_words(key) == want, key
        assert [int(w) for w in compiled_words(np.array(key, np.uint64))] == want, key


@pytest.mark.parametrize("compiled", [True, False])
def test_stream_rng_is_numpy_generator(compiled, monkeypatch):
    if not compiled:                                    # as in a process without numba
        monkeypatch.setattr(seeding, "sys", type("S", (), {"modules": {}})())
    rng = np.random.default_rng(3)
    for n in range(0, 6):
        for _ in range(40):
            seed = int(rng.integers(-2**40, 2**40))
            extra = [int(e) for e in rng.integers(-2**40, 2**40, n)]
            a, b = numpy_rng(seed, "planner.goa", *extra), stream_rng(seed, "planner.goa", *extra)
            assert a.bit_generator.state == b.bit_generator.state
            assert np.array_equal(a.uniform(-1.0, 1.0, (7, 2)), b.uniform(-1.0, 1.0, (7, 2)))
            assert np.array_equal(a.standard_normal(5), b.standard_normal(5))


def test_the_sequence_is_numpys_for_the_rest():
    a, b = numpy_rng(5, "x", 9), stream_rng(5, "x", 9)
    ss = b.bit_generator.seed_seq
    assert list(ss.entropy) == list(a.bit_generator.seed_seq.entropy)
    assert np.array_equal(ss.generate_state(3), a.bit_generator.seed_seq.generate_state(3))
    for n in (2, 1):                                    # spawning goes on where it was
        assert [c.uniform() for c in b.spawn(n)] == [c.uniform() for c in a.spawn(n)]
    c = pickle.loads(pickle.dumps(b))
    assert c.uniform() == b.uniform() == a.uniform()
