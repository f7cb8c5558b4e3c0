"""The writer's histogram merge (app.passage_rollup.add_counts) against the reference
definition pack(unpack(blob) + counts), on both of its paths (dict and numpy)."""

from __future__ import annotations

import random

import pytest

from app.passage_rollup import _NUMPY_RECORDS, ZERO_BIN, add_counts, pack, unpack


@pytest.mark.parametrize("stored", [0, 1, _NUMPY_RECORDS - 1, _NUMPY_RECORDS, 3000])
def test_adding_counts_to_a_blob_is_the_packed_sum(stored: int) -> None:
    rng = random.Random(stored)
    for _ in range(40):
        keys = {(rng.randrange(12), rng.randrange(ZERO_BIN, 32768)) for _ in range(stored)}
        while len(keys) < stored:
            keys.add((rng.randrange(12), rng.randrange(ZERO_BIN, 32768)))
        old = {k: rng.choice([1, 255, 256, 65535, 65536, rng.randrange(1, 10**6)])
               for k in keys}
        new = {(rng.randrange(12), rng.choice([ZERO_BIN, 32767, rng.randrange(-500, 500)])):
               rng.randrange(1, 300) for _ in range(rng.randrange(1, 14))}
        for k in list(old)[: rng.randrange(0, 4)]:  # some bins already stored
            new[k] = rng.randrange(1, 70_000)
        expected = dict(old)
        for k, c in new.items():
            expected[k] = expected.get(k, 0) + c
        merged = add_counts(pack(old), new)
        assert merged == pack(expected)
        assert unpack(merged) == expected
