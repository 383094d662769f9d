"""Random generators for a run's executions: ``numpy.random.default_rng(key)``, bit for bit, made cheaply.

Every random stream of the simulator is a :class:`numpy.random.Generator` seeded from a key of whole numbers
such as (seed, purpose, execution). ``default_rng(key)`` costs ~18 µs, nearly all of it in
:class:`numpy.random.SeedSequence` (hashing the key's 32-bit words into a pool of four, then the pool into
the four 64-bit words that seed PCG64), and an execution of the paper's task makes two such generators:
more than all its draws together cost.

Here the same hash (M. O'Neill's ``seed_seq_fe``, as numpy writes it) runs on numpy arrays over a *block*
of consecutive executions at once — the key's other numbers fixed, ``key[vary]`` running over
``start … start + BLOCK - 1`` — in uint32 arithmetic, which wraps modulo 2³² as the C code does. The words of
a block are kept (a few blocks, least recently used dropped), and each execution's generator is then a
PCG64 handed its four words by :class:`_Words` (any :class:`~numpy.random.bit_generator.ISeedSequence` can
seed a bit generator), about 1 µs. The state is exactly ``default_rng(key)``'s: tests/test_sim_seeding.py
compares them for keys at the 32-bit word boundaries and for random keys.

Blocks are aligned to multiples of ``BLOCK`` (a power of two below 2³²), so the varying number has the same
count of 32-bit words throughout a block, as the hash's input must.

A stream that only draws a few doubles (an execution's placement: two uniform offsets) need not be a numpy
generator at all: :class:`Doubles` is PCG64 itself on Python integers (numpy's ``pcg64.h``: the 128-bit LCG
step, then the XSL-RR output), seeded from the same four words as ``pcg64_set_seed`` seeds it, and its
:meth:`~Doubles.random` and :meth:`~Doubles.uniform` are numpy's ``next_double`` and ``random_uniform``.
Made in ~1 µs and drawn in ~0.5 µs, where numpy's generator takes ~10 µs to make (its bit generator, lock
and capsule) and a scalar ``uniform`` call ~4 µs. The test compares its draws with ``default_rng(key)``'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.random.bit_generator import ISeedSequence

if TYPE_CHECKING:
    import numpy.typing as npt

#: Executions whose seed words are hashed together (0.2 µs an execution; a block takes ~0.25 ms).
BLOCK = 1024

_MASK = 0xFFFFFFFF
_POOL = 4  # SeedSequence's default pool size (32-bit words)
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875  # hashing the key into the pool
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED  # hashing the pool into the state
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_SHIFT = np.uint32(16)


def _constants(init: int, mult: int, count: int) -> list[tuple[np.uint32, np.uint32]]:
    """The hash's (xor, multiplier) pairs in the order it uses them: they do not depend on the data."""
    pairs, h = [], init
    for _ in range(count):
        before, h = h, h * mult & _MASK
        pairs.append((np.uint32(before), np.uint32(h)))
    return pairs


_WORDS = 16  # the longest key served here, in 32-bit words
#: The pool's 4 hashes, its 12 cross-mixes, 4 for each word beyond the pool's.
_HASH_A = _constants(_INIT_A, _MULT_A, _POOL + _POOL * (_POOL - 1) + _POOL * (_WORDS - _POOL))
_HASH_B = _constants(_INIT_B, _MULT_B, 8)  # 4 uint64 words are 8 uint32 ones
_MIX = (np.uint32(_MIX_L), np.uint32(_MIX_R))


def words(n: int) -> list[int]:
    """The 32-bit words SeedSequence makes of a whole number ≥ 0, least significant first (0 is one word)."""
    out = [n & _MASK]
    n >>= 32
    while n:
        out.append(n & _MASK)
        n >>= 32
    return out


def generator(key: Sequence[int], vary: int) -> np.random.Generator:
    """``numpy.random.default_rng(list(key))``, whose number ``key[vary]`` (an execution) runs on call to call."""
    k = key[vary]
    start = k - k % BLOCK
    block = _block((*key[:vary], start, *key[vary + 1 :]), vary)
    if block is None:  # not a key this simulator makes: numpy hashes it (or refuses it) itself
        return np.random.default_rng(list(key))
    # numpy's stub names SeedSequence alone; a bit generator takes any ISeedSequence (its documentation).
    return np.random.Generator(np.random.PCG64(_Words(block[k - start])))  # type: ignore[arg-type]


def doubles(key: Sequence[int], vary: int) -> Doubles | np.random.Generator:
    """``default_rng(list(key))`` for a stream that draws only :meth:`~Doubles.random` and scalar
    :meth:`~Doubles.uniform`: a :class:`Doubles` (numpy's own generator for a key the blocks do not serve)."""
    k = key[vary]
    start = k - k % BLOCK
    words = _block_words((*key[:vary], start, *key[vary + 1 :]), vary)
    if words is None:
        return np.random.default_rng(list(key))
    return Doubles(words[k - start])


#: PCG64's multiplier (PCG_DEFAULT_MULTIPLIER_128) and its 128- and 64-bit words.
_PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_MASK_128 = (1 << 128) - 1
_MASK_64 = (1 << 64) - 1


class Doubles:
    """PCG64's doubles on Python integers: a generator seeded with ``words`` (the four uint64 words
    SeedSequence makes) draws the same :meth:`random` and :meth:`uniform` numbers as this does."""

    def __init__(self, words: Sequence[int]) -> None:
        increment = ((words[2] << 64 | words[3]) << 1 | 1) & _MASK_128
        state = (increment + (words[0] << 64 | words[1])) & _MASK_128  # the state 0 stepped, plus the seed's
        self._increment = increment
        self._state = (state * _PCG_MULT + increment) & _MASK_128

    def random(self) -> float:
        """``Generator.random()``: the top 53 bits of the next output over 2⁵³ (``0.0 + 1.0 · x`` is x)."""
        return self.uniform(0.0, 1.0)

    def uniform(self, low: float, high: float) -> float:
        """``Generator.uniform(low, high)`` for two finite floats: the top 53 bits of the next output over 2⁵³,
        scaled (a placement's draws)."""
        state = self._state = (self._state * _PCG_MULT + self._increment) & _MASK_128
        word, turn = (state >> 64 ^ state) & _MASK_64, state >> 122
        word = (word >> turn | word << (64 - turn)) & _MASK_64
        return low + (high - low) * ((word >> 11) * (1.0 / 9007199254740992.0))

    def normal(self, loc: float, scale: float) -> float:
        """Not drawn here (numpy's ziggurat): a stream that draws normals is a numpy generator."""
        raise NotImplementedError("Doubles draw uniform numbers only; normals come from numpy's generator")


@lru_cache(maxsize=8)
def _block_words(template: tuple[int, ...], vary: int) -> list[list[int]] | None:
    """:func:`_block` as Python integers."""
    block = _block(template, vary)
    return None if block is None else block.tolist()


class _Words(ISeedSequence):
    """A seed sequence that hands a bit generator the words already computed (PCG64 asks for 4 uint64)."""

    def __init__(self, state: npt.NDArray[np.uint64]) -> None:
        self.state = state

    def generate_state(self, n_words: int, dtype: npt.DTypeLike = np.uint32) -> npt.NDArray[np.uint64]:
        # PCG64 passes the type np.uint64 itself: asked first, as making a dtype to compare costs ~2,500
        # instructions, every execution
        if n_words != 4 or (dtype is not np.uint64 and np.dtype(dtype) != np.uint64):
            raise NotImplementedError("these words seed a PCG64 only")
        return self.state


@lru_cache(maxsize=8)
def _block(template: tuple[int, ...], vary: int) -> npt.NDArray[np.uint64] | None:
    """PCG64's seed words (BLOCK × 4, uint64) for ``template`` with ``template[vary]`` + 0 … BLOCK - 1;
    None for a negative number (numpy refuses it), a key longer than the constants here serve, or an
    execution beyond 2⁶³ (numpy's integers)."""
    start = template[vary]
    if min(template) < 0 or sum(len(words(part)) for part in template) > _WORDS or start >= 2**63 - BLOCK:
        return None
    runs = np.arange(start, start + BLOCK, dtype=np.uint64)
    entropy: list[npt.NDArray[np.uint32]] = []
    for i, part in enumerate(template):
        if i == vary:
            shifts = range(len(words(start)))
            entropy.extend((runs >> np.uint64(32 * j) & np.uint64(_MASK)).astype(np.uint32) for j in shifts)
        else:
            entropy.extend(np.full(BLOCK, w, dtype=np.uint32) for w in words(part))
    hashes = iter(_HASH_A)

    def hashmix(value: npt.NDArray[np.uint32]) -> npt.NDArray[np.uint32]:
        before, after = next(hashes)
        value = (value ^ before) * after
        return value ^ (value >> _SHIFT)

    def mix(x: npt.NDArray[np.uint32], y: npt.NDArray[np.uint32]) -> npt.NDArray[np.uint32]:
        result: npt.NDArray[np.uint32] = x * _MIX[0] - y * _MIX[1]
        return result ^ (result >> _SHIFT)

    zero = np.zeros(BLOCK, dtype=np.uint32)
    pool = [hashmix(entropy[i] if i < len(entropy) else zero) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(_POOL, len(entropy)):
        for dst in range(_POOL):
            pool[dst] = mix(pool[dst], hashmix(entropy[src]))
    state = np.empty((BLOCK, 8), dtype=np.uint32)
    for i, (before, after) in enumerate(_HASH_B):
        value = (pool[i % _POOL] ^ before) * after
        state[:, i] = value ^ (value >> _SHIFT)
    # As SeedSequence does: pairs of little-endian 32-bit words read as 64-bit ones.
    seeded: npt.NDArray[np.uint64] = state.astype("<u4").view("<u8").astype(np.uint64)
    return seeded
