"""The EKF's and the mean baseline's per-step kernels against their Python forms, bit for bit."""

import numpy as np
import pytest

from estimators import naming


def _mean_rows_inputs(gen, n, clusters, anonymous):
    """Random rows of ``mean_fusion`` for ``n`` robots (two teams) and a teammate memory."""
    signs = np.where(np.arange(n) < n // 2, 1, -1)
    g_mean = gen.uniform(-4, 4, (clusters, 2))
    A = gen.normal(size=(clusters, 2, 2)) * 0.1
    g_cov = A @ A.swapaxes(-1, -2)
    owner, group, kind, ident = [], [], [], []
    for me in range(n):
        mates = [j for j in range(n) if signs[j] == signs[me] and j != me]
        for g in gen.permutation(clusters)[:gen.integers(0, clusters + 1)]:
            k = int(gen.choice([1, 2, 3], p=[0.4, 0.2, 0.4] if not anonymous else [0.2, 0.0, 0.8]))
            owner.append(me)
            group.append(int(g))
            kind.append(k)
            ident.append(int(gen.choice(mates + [me])) if k == 2 else -1)  # a name may repeat, or be the robot itself
    last = gen.uniform(-4, 4, (n, n, 2))
    order = np.zeros((n, n), dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    for me in range(n):
        mates = [j for j in range(n) if signs[j] == signs[me] and j != me]
        known = list(gen.permutation(mates)[:gen.integers(0, len(mates) + 1)])
        order[me, :len(known)] = known
        count[me] = len(known)
    i = np.int64
    return (np.array(owner, dtype=i), np.array(group, dtype=i), np.array(kind, dtype=i), np.array(ident, dtype=i), g_mean,
            g_cov, last, order, count)


@pytest.mark.parametrize("n, clusters, anonymous", [(2, 2, False), (8, 6, False), (8, 9, True), (12, 8, True)])
def test_mean_rows_equal_the_python_form(n, clusters, anonymous):
    """Named, anonymous and repeated teammates, more free names than clusters and the
    reverse, far clusters left unnamed; the memory tables change alike. More than 8
    anonymous clusters of one robot: the kernel declines and changes nothing."""
    gen = np.random.default_rng(n + clusters)
    unnamed = named = declined = 0  # anonymous clusters given a name / left unnamed; kernel calls declined
    for _ in range(30):
        args = _mean_rows_inputs(gen, n, clusters, anonymous)
        a = [x.copy() for x in args]
        b = [x.copy() for x in args]
        got = naming.mean_rows(*a, 1.5)
        want = naming.mean_rows_python(*b, 1.5)
        owner, kind, ident = args[0], args[2], args[3]
        if not got[0]:
            declined += 1
            assert np.bincount(owner[kind == 3], minlength=n).max() > 8
            assert all(np.array_equal(x, y) for x, y in zip(a, args))
            continue
        for x, y in zip(got, want):
            np.testing.assert_array_equal(x, y)
        for x, y in zip(a[6:], b[6:]):
            np.testing.assert_array_equal(x, y)
        given = int((got[3] >= 0).sum()) - len({(o, j) for o, k, j in zip(owner, kind, ident) if k == 2 and o != j})
        named += given
        unnamed += int((kind == 3).sum()) - given
        assert not (got[3] == got[1]).any()  # a robot never names itself
    assert (named > 0 and unnamed > 0) or n == 2
    assert (declined > 0) == (clusters > 8) and declined < 30
