"""Pure fusion rules for team estimates: fusion of several estimates of one quantity,
propagation to a common time, gating and association of track sets.

All functions are stateless and return new arrays. Estimates are in the field frame
(metres); covariances are in m^2 (and matching units for other state components). Two
fusion rules are offered:

- :func:`information_fusion`, exact when the sources' errors are independent (e.g. two
  robots' own-camera estimates of a ball that neither has received from the other);
- :func:`covariance_intersection` (CI), consistent for any unknown cross-correlation (e.g.
  estimates that share an earlier exchange, or a robot's tracks built with its own pose
  error), at the price of a larger covariance.

Association (:func:`associate`, :func:`merge_track_sets`) is gated Hungarian assignment
(the exact minimum-cost assignment :func:`estimators.kernels.linear_assignment`) on the Mahalanobis cost d' (Pa + Pb)^-1 d, as in
``estimators/tracks.py``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.special import chdtrc, chdtri
from scipy.stats import chi2

from .bank import symmetrize
from .kernels import ball_loo_nis, fuse_ball, linear_assignment

__all__ = ["information_fusion", "covariance_intersection", "nis", "chi2_gate", "chi2_bound", "random_walk_position",
           "associate", "merge_track_sets", "fuse_ball_sources", "leave_one_out_nis"]

_NO_MATCH = 1e12  # Hungarian cost of a pair beyond the gate (finite: scipy rejects all-infinite rows)


def _sources(means, covs, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated float copies of (k, d) means and (k, d, d) covariances (k >= 1)."""
    x, P = np.asarray(means, dtype=float), np.asarray(covs, dtype=float)
    if x.ndim != 2 or x.shape[0] < 1 or P.shape != (x.shape[0], x.shape[1], x.shape[1]):
        raise ValueError(f"{name}: means must be (k, d) with k >= 1 and covs (k, d, d); got {x.shape} and {P.shape}")
    return x, P


def information_fusion(means: np.ndarray, covs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fuse k estimates of one quantity whose errors are independent.

    Args:
        means: (k, d) estimates (field frame, SI units).
        covs: (k, d, d) their error covariances (symmetric positive definite).

    Returns:
        (x, P): (d,) fused mean and (d, d) fused covariance. For k = 2 this equals the
        Kalman update of source 0 by source 1 taken as a direct measurement (H = I).
    """
    x, P = _sources(means, covs, "information_fusion")
    infos = np.linalg.inv(P)  # P_i^-1
    P_f = symmetrize(np.linalg.inv(infos.sum(axis=0)))  # P = (sum P_i^-1)^-1
    x_f = P_f @ np.einsum("kij,kj->i", infos, x)  # x = P sum P_i^-1 x_i
    return x_f, P_f


def _ci_trace(w: np.ndarray, infos: np.ndarray) -> float:
    """trace(P) of CI with weights ``w`` (k,) and information matrices ``infos`` (k, d, d)."""
    return float(np.trace(np.linalg.inv(np.einsum("k,kij->ij", w, infos))))


def _ci_optimal_weights(infos: np.ndarray, w0: np.ndarray) -> np.ndarray:
    """Weights on the simplex minimising trace(P_CI), starting from ``w0`` (k,)."""
    k = len(infos)
    if k == 1:
        return np.ones(1)
    if k == 2:
        def f(a):
            return _ci_trace(np.array([a, 1.0 - a]), infos)
        res = minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-10})
        # the bounded search never evaluates the ends, where the optimum often lies
        a = min((0.0, 1.0, float(res.x)), key=f)
        return np.array([a, 1.0 - a])

    def f_jac(w):
        P = np.linalg.inv(np.einsum("k,kij->ij", w, infos))  # P = (sum w_i P_i^-1)^-1
        return np.trace(P), -np.einsum("ij,kjl,li->k", P, infos, P)  # d tr(P)/dw_i = -tr(P P_i^-1 P)

    res = minimize(f_jac, w0, jac=True, method="SLSQP", bounds=[(0.0, 1.0)] * k,
                   constraints=({"type": "eq", "fun": lambda w: w.sum() - 1.0, "jac": lambda w: np.ones(k)},),
                   options={"ftol": 1e-12, "maxiter": 200})
    w = np.clip(res.x, 0.0, 1.0)
    w = w / w.sum()
    return w if _ci_trace(w, infos) <= _ci_trace(w0, infos) else w0


def _check_weights(weights, k: int) -> np.ndarray:
    """Validated CI weights (k,): finite, >= 0, summing to 1 (within 1e-9)."""
    w = np.asarray(weights, dtype=float)
    if w.shape != (k,) or not np.isfinite(w).all() or (w < 0).any() or abs(w.sum() - 1.0) > 1e-9:
        raise ValueError(f"covariance_intersection: weights={w.tolist()!r} (must be {k} numbers >= 0 summing to 1)")
    return w


def covariance_intersection(means: np.ndarray, covs: np.ndarray, weights: np.ndarray | None = None,
                            optimal: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Covariance intersection of k estimates with unknown cross-correlations.

    Args:
        means: (k, d) estimates.
        covs: (k, d, d) their covariances.
        weights: (k,) weights >= 0 summing to 1, or None for the rule below.
        optimal: with ``weights=None``, choose the weights that minimise trace(P)
            numerically (a bounded scalar search for k = 2, SLSQP on the simplex otherwise)
            instead of the fast closed form w_i proportional to 1 / trace(P_i) (Niehsen 2002).

    Returns:
        (x, P, w): (d,) fused mean, (d, d) covariance and the (k,) weights used. P is
        consistent (P >= the true error covariance) whatever the correlation of the
        sources, provided each source is consistent.

    Raises:
        ValueError: bad shapes, invalid weights, or weights given together with ``optimal=True``.
    """
    x, P = _sources(means, covs, "covariance_intersection")
    if weights is not None and optimal:
        raise ValueError("covariance_intersection: give weights or optimal=True, not both")
    if weights is None:
        tr = np.trace(P, axis1=1, axis2=2)
        w = (1.0 / tr) / (1.0 / tr).sum()  # w_i ~ 1 / tr(P_i)
    else:
        w = _check_weights(weights, len(x))
    infos = np.linalg.inv(P)  # P_i^-1
    if weights is None and optimal:
        w = _ci_optimal_weights(infos, w)
    P_f = symmetrize(np.linalg.inv(np.einsum("k,kij->ij", w, infos)))  # P^-1 = sum w_i P_i^-1
    x_f = P_f @ np.einsum("k,kij,kj->i", w, infos, x)  # x = P sum w_i P_i^-1 x_i
    return x_f, P_f, w


def nis(x1: np.ndarray, P1: np.ndarray, x2: np.ndarray, P2: np.ndarray) -> float:
    """Normalised innovation squared of two independent estimates of one quantity.

    Args:
        x1, x2: (d,) estimates; P1, P2: (d, d) their covariances.

    Returns:
        d' (P1 + P2)^-1 d with d = x1 - x2: chi-square with d degrees of freedom when both
        estimates are consistent and independent.
    """
    d = np.asarray(x1, dtype=float) - np.asarray(x2, dtype=float)
    S = np.asarray(P1, dtype=float) + np.asarray(P2, dtype=float)  # S = P1 + P2
    return float(d @ np.linalg.solve(S, d))  # d' S^-1 d


@functools.lru_cache(maxsize=256)
def chi2_bound(dof: int, prob: float = 0.99) -> float:
    """chi2.ppf(prob, dof), cached (e.g. 9.21 for 2 dof at 0.99)."""
    if isinstance(dof, bool) or int(dof) != dof or dof < 1:
        raise ValueError(f"chi2_bound: dof={dof!r} (must be an integer >= 1)")
    if not 0.0 < prob < 1.0:
        raise ValueError(f"chi2_bound: prob={prob!r} (must lie in (0, 1))")
    return float(chi2.ppf(prob, int(dof)))


def chi2_sf(value: float, dof: int) -> float:
    """``chi2.sf(value, dof)``, the upper tail probability of one number: the function
    scipy's ``chi2.sf`` evaluates (``scipy.special.chdtrc``, the same float) without the
    distribution machinery around it (about 1 us instead of 60); 1 below 0 as ``chi2.sf``."""
    return 1.0 if value < 0 else float(chdtrc(dof, value))


def chi2_isf(p: float, dof: int) -> float:
    """``chi2.isf(p, dof)`` of one probability (``scipy.special.chdtri``, the same float)."""
    return float(chdtri(dof, p))


def chi2_gate(value: float, dof: int, prob: float = 0.99) -> bool:
    """True when ``value`` (a NIS or NEES) lies inside the chi-square gate: value <= chi2.ppf(prob, dof)."""
    return bool(value <= chi2_bound(dof, prob))


_EYE2 = np.eye(2)
_EYE2.setflags(write=False)


def random_walk_position(mean: np.ndarray, cov: np.ndarray, dt: float, speed_sigma: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Propagate position estimates by ``dt`` under a random walk of speed sigma ``speed_sigma``.

    Args:
        mean: (2,) or batched (k, 2) positions (m, field frame); returned unchanged (a copy).
        cov: (2, 2) or (k, 2, 2) covariances (m^2).
        dt: s to propagate (e.g. the age of a received report), a number or one per
            estimate (the batch shape of ``cov``); the added variance is the same for -dt
            (retrodiction is as uncertain as prediction).
        speed_sigma: m/s standard deviation of the unknown walking velocity.

    Returns:
        (mean, cov + (speed_sigma dt)^2 I).
    """
    if not (math.isfinite(dt) if isinstance(dt, float) else np.all(np.isfinite(dt))):
        raise ValueError(f"random_walk_position: dt={dt!r} (must be finite)")
    if not (math.isfinite(speed_sigma) and speed_sigma >= 0):
        raise ValueError(f"random_walk_position: speed_sigma={speed_sigma!r} (must be finite and >= 0)")
    P = np.asarray(cov, dtype=float)
    var = (speed_sigma * np.asarray(dt, dtype=float)) ** 2
    return np.array(mean, dtype=float), P + var[..., None, None] * _EYE2  # P + (s dt)^2 I


def _cost_matrix(means_a, covs_a, means_b, covs_b) -> np.ndarray:
    """(na, nb) Mahalanobis costs d' (Pa_i + Pb_j)^-1 d, d = a_i - b_j."""
    d = means_a[:, None, :] - means_b[None, :, :]  # (na, nb, d)
    S = covs_a[:, None] + covs_b[None, :]  # S = Pa + Pb
    return np.einsum("abi,abi->ab", d, np.linalg.solve(S, d[..., None])[..., 0])  # d' S^-1 d


def associate(means_a: np.ndarray, covs_a: np.ndarray, means_b: np.ndarray, covs_b: np.ndarray,
              gate: float = 9.21) -> tuple[np.ndarray, np.ndarray]:
    """Gated one-to-one assignment of two point sets.

    The Hungarian assignment minimises the summed Mahalanobis cost with every pair beyond
    the gate given a prohibitive cost, so it first maximises the number of gated pairs and
    then minimises their cost; pairs beyond the gate are then dropped.

    Args:
        means_a: (na, d) and covs_a (na, d, d): the first set.
        means_b: (nb, d) and covs_b (nb, d, d): the second set.
        gate: largest accepted cost (9.21: chi-square 2 dof at 99 %).

    Returns:
        (ia, ib): int index arrays of the accepted pairs (a[ia[j]] goes with b[ib[j]]),
        sorted by ia.
    """
    xa, Pa = np.asarray(means_a, dtype=float), np.asarray(covs_a, dtype=float)
    xb, Pb = np.asarray(means_b, dtype=float), np.asarray(covs_b, dtype=float)
    if not gate > 0:
        raise ValueError(f"associate: gate={gate!r} (must be > 0)")
    if len(xa) == 0 or len(xb) == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    cost = _cost_matrix(xa, Pa, xb, Pb)
    rows, cols = linear_assignment(np.where(cost <= gate, cost, _NO_MATCH))
    keep = cost[rows, cols] <= gate
    return rows[keep].astype(int), cols[keep].astype(int)


def _fuse_cluster(means: np.ndarray, covs: np.ndarray, rule: str) -> tuple[np.ndarray, np.ndarray]:
    """One cluster's (2,) mean and (2, 2) covariance by the named rule (a single track is kept)."""
    if len(means) == 1:
        return means[0].copy(), covs[0].copy()
    if rule == "ci":
        return covariance_intersection(means, covs)[:2]
    return information_fusion(means, covs)


def merge_track_sets(sets: list[tuple[np.ndarray, np.ndarray, np.ndarray]], gate: float = 9.21, rule: str = "ci"
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Merge several sources' track sets (e.g. the opponents each teammate tracks) into one.

    Sources are taken in order; each is associated (gated Hungarian, :func:`associate`)
    against the merged set built so far, its matched tracks join their clusters (which are
    re-fused) and the others start new clusters. Assignment is one-to-one, so a cluster
    never takes two tracks of one source.

    Args:
        sets: per source (means (k_i, 2) m, covs (k_i, 2, 2) m^2, ages (k_i,) s), all
            propagated to one common time by the caller (:func:`random_walk_position`).
        gate: association gate on d' (Pa + Pb)^-1 d.
        rule: "ci" (:func:`covariance_intersection`, fast weights) or "information"
            (:func:`information_fusion`, for independent sources).

    Returns:
        (means (m, 2), covs (m, 2, 2), ages (m,), support (m,) int): one row per cluster in
        order of creation; age is the youngest member's, support the number of sources.
    """
    if rule not in ("ci", "information"):
        raise ValueError(f"merge_track_sets: rule={rule!r} (must be 'ci' or 'information')")
    members: list[list[tuple[np.ndarray, np.ndarray, float]]] = []  # (mean, cov, age) of each cluster's tracks
    means, covs = np.zeros((0, 2)), np.zeros((0, 2, 2))  # the clusters' fused estimates so far
    for s, (x_s, P_s, age_s) in enumerate(sets):
        x_s, P_s, age_s = np.asarray(x_s, dtype=float), np.asarray(P_s, dtype=float), np.asarray(age_s, dtype=float)
        if x_s.shape != (len(x_s), 2) or P_s.shape != (len(x_s), 2, 2) or age_s.shape != (len(x_s),):
            raise ValueError(f"merge_track_sets: source {s} must give means (k, 2), covs (k, 2, 2) and ages (k,); "
                             f"got {x_s.shape}, {P_s.shape} and {age_s.shape}")
        ia, ib = associate(means, covs, x_s, P_s, gate)
        for c, j in zip(ia, ib):
            members[c].append((x_s[j], P_s[j], age_s[j]))
        unmatched = np.ones(len(x_s), dtype=bool)
        unmatched[ib] = False
        new = np.flatnonzero(unmatched)  # the tracks no cluster took, ascending
        members.extend([(x_s[j], P_s[j], age_s[j])] for j in new)
        means, covs = np.concatenate([means, x_s[new]]), np.concatenate([covs, P_s[new]])
        for c in ia:  # only the clusters that grew are re-fused
            ms = members[c]
            means[c], covs[c] = _fuse_cluster(np.array([m[0] for m in ms]), np.array([m[1] for m in ms]), rule)
    ages = np.array([min(m[2] for m in ms) for ms in members], dtype=float)
    support = np.array([len(ms) for ms in members], dtype=int)
    return means, covs, ages, support


def fuse_ball_sources(x: np.ndarray, P: np.ndarray, age: np.ndarray, ok: np.ndarray, fresh_age: float,
                      gate: float, prefer: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The team ball of N receivers from S sources each (their own estimate and teammates' reports).

    Rule (see :mod:`estimators.fused`): sources seen within ``fresh_age`` have independent
    errors (different cameras, little unseen motion since) and are fused by the
    information sum, after dropping the one most inconsistent with the others (NIS of its
    position against the information sum of the other fresh sources above ``gate``; of two
    that disagree, the one not in ``prefer``, e.g. a teammate's report rather than the
    receiver's own camera). Without fresh sources the stale ones share the
    ball's unseen motion since their sightings (correlated errors): the ones consistent with
    the most precise of them are combined by covariance intersection with the fast weights
    w_s ~ 1 / trace(P_s).

    Args:
        x: (N, S, 4) ball estimates (x, y, vx, vy) at the receiving time, field frame.
        P: (N, S, 4, 4) their covariances.
        age: (N, S) seconds since each source's last sighting.
        ok: (N, S) which sources exist (and may be used).
        fresh_age: s.
        gate: chi-square bound (2 dof) of the position NIS.
        prefer: (N, S) sources kept when two disagree equally (default none).

    Returns:
        (x (N, 4), P (N, 4, 4), age (N,), exists (N,), used (N, S)): the fused ball, the
        age of its freshest source, whether there is one, and which sources it used
        (:func:`leave_one_out_nis` gives each source's consistency with the others).
    """
    c = np.ascontiguousarray
    prefer = np.zeros(ok.shape, dtype=bool) if prefer is None else prefer
    return fuse_ball(c(x, dtype=float), c(P, dtype=float), c(age, dtype=float), c(ok, dtype=bool), c(prefer, dtype=bool),
                     float(fresh_age), float(gate))


def leave_one_out_nis(x: np.ndarray, P: np.ndarray, fresh: np.ndarray) -> np.ndarray:
    """(N, S) NIS of each source's position against the information sum of the other
    ``fresh`` sources of its row (NaN where there is no other), as in
    :func:`fuse_ball_sources` (``x`` (N, S, 4), ``P`` (N, S, 4, 4), ``fresh`` (N, S))."""
    c = np.ascontiguousarray
    return ball_loo_nis(c(x, dtype=float), c(P, dtype=float), c(fresh, dtype=bool))
