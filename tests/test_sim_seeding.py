"""The simulator's generators are numpy's ``default_rng(key)``, bit for bit, however cheaply they are made."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rplang.backends.sim import seeding

# Whole numbers at and around the 32-bit word boundaries SeedSequence splits a number at, and at the
# boundaries of the blocks the seed words are hashed in.
EDGES = [0, 1, 2, seeding.BLOCK - 1, seeding.BLOCK, 2**32 - 1, 2**32, 2**32 + 1, 2**40 + 7, 2**63 - 1]


def same(mine: np.random.Generator, key: list[int]) -> None:
    theirs = np.random.default_rng(key)
    assert mine.bit_generator.state == theirs.bit_generator.state
    assert mine.standard_normal(70).tolist() == theirs.standard_normal(70).tolist()
    assert mine.random(70).tolist() == theirs.random(70).tolist()
    assert mine.uniform(-240.0, 240.0) == theirs.uniform(-240.0, 240.0)


@pytest.mark.parametrize("seed", EDGES)
@pytest.mark.parametrize("execution", EDGES)
def test_the_simulator_keys_seed_as_default_rng(seed: int, execution: int) -> None:
    same(seeding.generator((seed, 1, execution), vary=2), [seed, 1, execution])  # a noise stream
    same(seeding.generator((seed, 0, execution, 0), vary=2), [seed, 0, execution, 0])  # a placement
    same(seeding.generator((seed, 4, 0, execution), vary=3), [seed, 4, 0, execution])  # a grasp


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 2**70), min_size=1, max_size=7),
    st.data(),
)
def test_any_key_seeds_as_default_rng(key: list[int], data: st.DataObject) -> None:
    vary = data.draw(st.integers(0, len(key) - 1))
    same(seeding.generator(tuple(key), vary), key)


def test_consecutive_executions_share_one_block_and_each_its_own_state() -> None:
    seeding._block.cache_clear()
    states = [
        seeding.generator((5, 1, k), vary=2).bit_generator.state
        for k in range(3 * seeding.BLOCK, 3 * seeding.BLOCK + 50)
    ]
    assert seeding._block.cache_info().misses == 1
    assert len({str(s) for s in states}) == 50
    assert states[7] == np.random.default_rng([5, 1, 3 * seeding.BLOCK + 7]).bit_generator.state


def test_keys_numpy_refuses_are_refused_as_numpy_refuses_them() -> None:
    with pytest.raises(ValueError, match="negative"):
        np.random.default_rng([1, -3])
    with pytest.raises(ValueError, match="negative"):
        seeding.generator((1, -3), vary=1)
    long = tuple(range(1, 20))  # more words than the block hash serves: numpy hashes it
    same(seeding.generator(long, vary=3), list(long))


def test_the_words_seed_a_pcg64_only() -> None:
    words = seeding._Words(np.zeros(4, dtype=np.uint64))
    with pytest.raises(NotImplementedError):
        np.random.MT19937(words)  # type: ignore[arg-type]


def same_doubles(
    mine: seeding.Doubles | np.random.Generator, key: list[int], bounds: list[tuple[float, float]]
) -> None:
    theirs = np.random.default_rng(key)
    for low, high in bounds:
        assert mine.uniform(low, high) == theirs.uniform(low, high)
        assert mine.random() == theirs.random()


BOUNDS = [(-240.0, 240.0), (-10.0, 10.0), (0.0, 1.0), (-1e-300, 1e-300), (3.0, 3.0), (-1e300, 1e300)]


@pytest.mark.parametrize("seed", EDGES)
@pytest.mark.parametrize("execution", EDGES)
def test_a_placement_draws_default_rngs_doubles_in_python(seed: int, execution: int) -> None:
    """PCG64 on Python integers draws numpy's uniforms and doubles, from the first (the paper's two offsets)."""
    mine = seeding.doubles((seed, 0, execution, 0), vary=2)
    assert isinstance(mine, seeding.Doubles) == (execution < 2**63 - seeding.BLOCK)  # beyond: numpy's own
    same_doubles(mine, [seed, 0, execution, 0], BOUNDS * 20)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 2**70), min_size=1, max_size=7),
    st.data(),
    st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(0.0, 1e6)), min_size=1, max_size=40),
)
def test_any_key_draws_default_rngs_doubles(
    key: list[int], data: st.DataObject, spans: list[tuple[float, float]]
) -> None:
    vary = data.draw(st.integers(0, len(key) - 1))
    same_doubles(seeding.doubles(tuple(key), vary), key, [(low, low + width) for low, width in spans])


def test_doubles_draw_no_normals_and_refused_keys_are_numpys() -> None:
    with pytest.raises(NotImplementedError):
        seeding.Doubles([1, 2, 3, 4]).normal(0.0, 1.0)
    with pytest.raises(ValueError, match="negative"):
        seeding.doubles((1, -3), vary=1)
