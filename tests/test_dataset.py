"""DataSet.since reads each column's range at once: the same tuples, the same Python types, as indexing one by one.
DataSet.by_offset keeps the window's stable order by offset as it slides: the argsort's permutation, always."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from rplang.engine.changefn import fit
from rplang.engine.dataset import ROOT, SOURCES, DataSet
from rplang.engine.record import DataTuple


def test_since_gives_what_indexing_gives() -> None:
    data = DataSet(capacity=2)  # grown past its first capacity
    for i in range(7):
        data.append(0.1 * i - 0.3, -2.5 * i, 1.25 + i, SOURCES[i % len(SOURCES)], 40 + i)
    for start in (0, 3, 6, 7, 9):
        got = data.since(start)
        assert got == [data[i] for i in range(start, len(data))]
        for row in got:
            assert [type(v) for v in row] == [float, float, float, str, int]


# ---- DataSet.by_offset: the stable order by offset, kept as the window slides ----------------------------------


def _argsort(data: DataSet, window: int | None) -> np.ndarray:
    return np.argsort(np.append(data.view(window).x, ROOT), kind="stable")


def _offset(rng: np.random.Generator) -> float:
    """Offsets with many ties, both zeros (the root's ties: argsort and bisect count -0.0 equal to 0.0) and the odd
    distinct one."""
    return float(rng.choice([0.0, -0.0, 1.0, -1.0, 0.5 * int(rng.integers(-4, 5)), rng.normal()]))


@pytest.mark.parametrize("seed", range(6))
def test_by_offset_is_the_stable_argsort_over_random_slides_with_ties(seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = DataSet(capacity=2)  # grown as it goes: the order must not keep a column that was replaced
    window: int | None = None if seed == 0 else int(rng.integers(1, 40))
    slides = 0
    for _ in range(600):
        r = rng.random()
        if r < 0.01:
            data.clear()
        elif r < 0.02:  # a store's tuples restored at once
            data.extend([DataTuple(_offset(rng), 1.0, 0.0, "import", 0) for _ in range(int(rng.integers(1, 90)))])
        for _ in range(int(rng.integers(0, 4))):  # a session's tuples (mostly one gone, one new)
            data.append(_offset(rng), float(rng.normal()), 0.0, "secant", 0)
        asked = window if rng.random() > 0.05 else int(rng.integers(1, 60))  # FORGET's window changed
        got = data.by_offset(asked)
        assert got.tolist() == _argsort(data, asked).tolist()
        slides += len(data) > 0
    assert slides > 300


def test_by_offset_puts_the_root_after_the_window_last_among_its_ties() -> None:
    data = DataSet()
    for x in (0.0, 1.0, -0.0, 0.0):
        data.append(x, 1.0, 0.0, "update", 0)
    assert data.by_offset(None).tolist() == [0, 2, 3, 4, 1]
    for x in (0.0, -1.0):  # slid: the new zero goes before the root, not after it
        data.append(x, 1.0, 0.0, "update", 0)
    assert data.by_offset(4).tolist() == [3, 0, 1, 2, 4]
    data.append(-0.0, 1.0, 0.0, "update", 0)  # slid by one: a new -0.0 ties with the root as 0.0 does
    assert data.by_offset(4).tolist() == [2, 0, 1, 3, 4] == _argsort(data, 4).tolist()


def test_by_offset_survives_a_pickle() -> None:
    data = DataSet()
    for i in range(30):
        data.append(float(i % 7) - 3.0, 1.0, 0.0, "update", 0)
    before = data.by_offset(10).tolist()
    copy = pickle.loads(pickle.dumps(data))
    copy.append(0.0, 1.0, 0.0, "update", 0)
    data.append(0.0, 1.0, 0.0, "update", 0)
    assert copy.by_offset(10).tolist() == data.by_offset(10).tolist() == _argsort(data, 10).tolist()
    assert before != data.by_offset(10).tolist()


@pytest.mark.parametrize(("kind", "isotonic"), [("isotonic", None), ("pchip", None), ("hybrid", True)])
def test_a_fit_given_the_kept_order_has_the_sorted_fits_floats(kind: str, isotonic: bool | None) -> None:
    rng = np.random.default_rng(7)
    data = DataSet()
    window = 60
    weights = 0.97 ** np.arange(window - 1, -1, -1, dtype=float)
    for step in range(200):
        x = float(np.round(rng.normal(0.0, 5.0), 1))  # rounded: tied offsets, pooled before PAVA
        data.append(x, float(np.round(2.0 * x + rng.normal(0.0, 1.0))), 0.0, "secant", 0)
        view = data.view(window)
        w = weights[-len(view) :]
        kept = fit(kind, view.x, view.s, 1.0, w, isotonic, checked=True, order=data.by_offset(window))
        sorted_here = fit(kind, view.x, view.s, 1.0, w, isotonic, checked=True)
        assert kept.knots_x.tobytes() == sorted_here.knots_x.tobytes(), step
        assert kept.knots_s.tobytes() == sorted_here.knots_s.tobytes(), step
