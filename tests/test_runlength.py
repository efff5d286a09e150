"""Run-length encoding (gaitlab.runlength): the one implementation every module uses."""

from __future__ import annotations

import numpy as np

from gaitlab.runlength import run_ids, run_lengths, run_starts, runs, true_runs


def test_run_lengths_round_trip_on_random_codes():
    rng = np.random.default_rng(3)
    x = rng.integers(0, 3, 500) * (rng.random(500) < 0.9)
    starts, lengths, values = run_lengths(x)
    np.testing.assert_array_equal(np.repeat(values, lengths), x)
    assert np.all(values[1:] != values[:-1])  # maximal runs: neighbours differ
    assert lengths.sum() == len(x) and starts[0] == 0
    # the hand-written loop it replaces
    expected, k = [], 0
    for i in range(1, len(x) + 1):
        if i == len(x) or x[i] != x[k]:
            expected.append((k, i, int(x[k])))
            k = i
    assert runs(x) == expected


def test_known_runs_and_empty_input():
    assert runs([2, 2, 0, 1, 1, 1]) == [(0, 2, 2), (2, 3, 0), (3, 6, 1)]
    assert true_runs([False, True, True, False, True]) == [(1, 3), (4, 5)]
    assert true_runs([True, True]) == [(0, 2)] and true_runs([False]) == []
    assert runs([]) == [] and true_runs(np.zeros(0, bool)) == []
    starts, lengths, values = run_lengths(np.zeros(0, int))
    assert starts.size == lengths.size == values.size == 0
    np.testing.assert_array_equal(run_ids([5, 5, 1, 1, 5]), [0, 0, 1, 1, 2])


def test_rows_are_compared_whole():
    """(N, 2): a run ends when either column changes (states within groups)."""
    x = np.array([[1, 0], [1, 0], [1, 1], [2, 1], [2, 1]])
    np.testing.assert_array_equal(run_starts(x), [0, 2, 3])
    _, lengths, values = run_lengths(x)
    np.testing.assert_array_equal(lengths, [2, 1, 2])
    np.testing.assert_array_equal(values, [[1, 0], [1, 1], [2, 1]])
