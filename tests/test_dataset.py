"""DataSet.since reads each column's range at once: the same tuples, the same Python types, as indexing one by one."""

from __future__ import annotations

from rplang.engine.dataset import SOURCES, DataSet


def test_since_gives_what_indexing_gives() -> None:
    data = DataSet(capacity=2)  # grown past its first capacity
    for i in range(7):
        data.append(0.1 * i - 0.3, -2.5 * i, 1.25 + i, SOURCES[i % len(SOURCES)], 40 + i)
    for start in (0, 3, 6, 7, 9):
        got = data.since(start)
        assert got == [data[i] for i in range(start, len(data))]
        for row in got:
            assert [type(v) for v in row] == [float, float, float, str, int]
