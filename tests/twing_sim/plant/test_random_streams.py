"""The plant's random streams (DESIGN.md seeds)."""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.plant.random_streams import NormalBlocks, stream_generator, vehicle_seed_sequences


def test_seed_sequences():
    (one,) = vehicle_seed_sequences(5, 1)
    assert one.entropy == 5 and one.spawn_key == ()
    many = vehicle_seed_sequences(5, 3)  # a scalar seed for a batch: its spawned children
    assert [s.spawn_key for s in many] == [(0,), (1,), (2,)]
    root = np.random.SeedSequence(9)
    vehicle_seed_sequences(root, 4)
    stream_generator(root, "x")
    assert root.n_children_spawned == 0  # the caller's SeedSequence is never mutated
    listed = vehicle_seed_sequences([1, np.random.SeedSequence(2)], 2)
    assert [s.entropy for s in listed] == [1, 2]
    assert len({vehicle_seed_sequences(None, 1)[0].entropy for _ in range(3)}) == 3
    for bad in ([1, 2], -1, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            vehicle_seed_sequences(bad, 3)
    a, b = stream_generator(one, "a").standard_normal(4), stream_generator(one, "b").normal(4)
    assert not np.array_equal(a, b)
    assert np.array_equal(a, stream_generator(vehicle_seed_sequences(5, 1)[0], "a")
                          .standard_normal(4))


def test_normal_blocks_read_each_stream_in_order():
    def gens(seed):
        return [[np.random.default_rng(seed), np.random.default_rng(seed + 1)]]
    blocks = NormalBlocks(gens(3), (3, 1), rows=8)
    got = [[], []]
    rng = np.random.default_rng(0)
    for _ in range(60):  # consume irregularly, refilling whenever a stream is low
        for s in range(2):
            for _ in range(rng.integers(0, 3)):
                if blocks.cursor[0, s] >= blocks.rows - 1:
                    blocks.refill()
                row = blocks.buffer[0, s, blocks.cursor[0, s], :blocks.widths[s]]
                got[s].append(row.copy())
                blocks.cursor[0, s] += 1
        if rng.random() < 0.3:
            blocks.refill()
    ref = gens(3)[0]
    for s, w in enumerate((3, 1)):
        expected = ref[s].standard_normal((len(got[s]), w))
        assert np.array_equal(np.array(got[s]), expected)
