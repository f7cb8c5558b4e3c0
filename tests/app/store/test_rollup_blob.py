"""The writer's histogram merge (app.passage_rollup.add_counts) against the reference
definition pack(unpack(blob) + counts), on each of its paths (dict, numpy, and counts added
in place when every bin is already stored)."""

from __future__ import annotations

import math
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


@pytest.mark.parametrize("stored", [_NUMPY_RECORDS, 3000])
def test_adding_to_stored_bins_only_is_the_packed_sum(stored: int) -> None:
    """The in-place path (every new bin already stored), at and across a count width: a
    count that outgrows its width widens the whole blob."""
    rng = random.Random(stored)
    for width_top in (200, 255, 65_000, 65_535, 10**6):
        keys = sorted({(rng.randrange(12), rng.randrange(ZERO_BIN, 32768))
                       for _ in range(2 * stored)})[:stored]
        old = {k: rng.randrange(1, width_top) for k in keys}
        old[keys[0]] = width_top - 1
        for bump in (1, 2):  # the top count reaches width_top, then width_top + 1
            new = {keys[0]: bump, **{k: 1 for k in rng.sample(keys[1:], 11)}}
            expected = dict(old)
            for k, c in new.items():
                expected[k] += c
            merged = add_counts(pack(old), new)
            assert merged == pack(expected), (width_top, bump)
            assert unpack(merged) == expected


@pytest.mark.parametrize("cells", [4_000_000, 50])  # one dense table; a chunk of groups each
def test_p95_is_the_upper_edge_of_the_nearest_rank_bin(
        cells: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Histograms.p95 against the definition: expand each (group, quantity)'s counts, sort,
    take the ceil(0.95 n)-th smallest bin, its upper edge (GAMMA ** bin; 0 for ZERO_BIN)."""
    import numpy as np

    from app import passage_rollup as rollup

    monkeypatch.setattr(rollup, "_DENSE_CELLS", cells)
    rng = np.random.default_rng(3)
    n = 5000
    hist = rollup.Histograms(rng.integers(0, 40, n), rng.integers(0, 12, n),
                             rng.choice(np.r_[ZERO_BIN, 32767, rng.integers(-400, 400, 60)], n),
                             rng.integers(1, 9, n))
    got = hist.p95()
    expected = {}
    for g, q in {(int(a), int(b)) for a, b in zip(hist.group, hist.quantity, strict=True)}:
        mine = (hist.group == g) & (hist.quantity == q)
        values = np.sort(np.repeat(hist.bin[mine], hist.count[mine]))
        k = int(values[-(-95 * len(values) // 100) - 1])
        expected[(g, q)] = 0.0 if k == ZERO_BIN else math.inf if k == 32767 else (
            rollup.upper_edges(np.array([k]))[0])
    assert got == expected
