"""The compiled strict-priority step (solver.ik.kernels.priority_step) on random matrices,
against an independent computation (SciPy null spaces and least squares)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import lstsq, null_space

from solver.ik import kernels


@dataclass(frozen=True)
class PriorityParams:
    """The kernel settings the priority step reads (lengths in the Jacobian's units)."""

    rtol: float = 1e-6
    atol: float = 1e-12
    damping_epsilon: float = 0.0
    damping_max: float = 0.0
    preservation_gain: float = 1.0
    lm: float = 0.0  # every level's Levenberg-Marquardt factor (λ² >= lm |e_k|²)


@dataclass(frozen=True, eq=False)
class Level:
    """One level on B frames: `J` (B, m, n), `e` (B, m), `recruited` (n,) bool."""

    J: np.ndarray
    e: np.ndarray
    recruited: np.ndarray


def prioritized_step(levels, *, params, preserve_error=None, start=None, free=None, pull=None):
    """Δθ (B, n): the kernel's step frame by frame on the stacked levels (highest first);
    `pull` (pull_to (B, n), gain, weights (L,)): the levels pulled (SolverSettings.pop_pull)."""
    B, n = levels[0].J.shape[0], levels[0].J.shape[2]
    st_vec = np.zeros(kernels.N_SETTINGS)
    st_vec[kernels.S_RTOL], st_vec[kernels.S_ATOL] = params.rtol, params.atol
    st_vec[kernels.S_EPS], st_vec[kernels.S_LAM] = params.damping_epsilon, params.damping_max
    st_vec[kernels.S_ALPHA] = params.preservation_gain
    st_vec[kernels.S_MAX_STEP] = st_vec[kernels.S_MAX_PSTEP] = np.inf
    level_start = np.cumsum([0] + [lv.J.shape[1] for lv in levels]).astype(np.int64)
    recruit = np.array([lv.recruited for lv in levels], dtype=bool)
    out = np.zeros((B, n))
    for b in range(B):
        A = np.ascontiguousarray(np.concatenate([lv.J[b] for lv in levels]))
        e = np.concatenate([lv.e[b] for lv in levels])
        kernels.priority_step(
            A,
            e,
            level_start,
            recruit,
            np.full(len(levels), params.lm),
            np.ones(n, dtype=bool) if free is None else free[b].copy(),
            np.zeros(n) if start is None else start[b].copy(),
            np.zeros(n) if preserve_error is None else preserve_error[b].copy(),
            preserve_error is not None,
            np.ones(n),
            st_vec,
            np.empty_like(A),
            out[b],
            (np.zeros(n), 0.0, np.zeros(len(levels)))
            if pull is None
            else (pull[0][b].copy(), float(pull[1]), np.asarray(pull[2], float)),
        )
    return out


def assert_same_achieved(level, d, d_ref):
    """The level's rows (B, m, n) move by the same under the steps d and d_ref (B, n)."""
    np.testing.assert_allclose(
        np.einsum("bmn,bn->bm", level.J, d),
        np.einsum("bmn,bn->bm", level.J, d_ref),
        atol=1e-8 * (1 + np.abs(level.J).max()),
    )


def orthonormal_rows(A, rtol):
    """The kernel's thresholded basis of A's rows (B, M, n), dropped rows as zero rows."""
    out = np.zeros_like(A)
    for b in range(A.shape[0]):
        N = np.zeros_like(A[b])
        # The kernel packs the kept rows first; spread them back to their row positions.
        count = kernels._basis(A[b], 0, A.shape[1], N, rtol, 1e-12, 0)
        kept = [q for q in range(A.shape[1]) if _kept_row(A[b], q, rtol)]
        assert len(kept) == count
        out[b, kept] = N[:count]
    return out


def _kept_row(A, q, rtol):
    """Row q is independent of the rows before it (relative residual above rtol)."""
    if not np.linalg.norm(A[q]) > 1e-12:
        return False
    if q == 0:
        return True
    coef = lstsq(A[:q].T, A[q])[0]
    return np.linalg.norm(A[q] - A[:q].T @ coef) > rtol * np.linalg.norm(A[q])


EXACT = PriorityParams(rtol=1e-9, atol=1e-12)  # no damping: each level is an exact LS optimum
RCOND = 1e-9  # the reference's rank threshold (relative singular value)
DAMPED = PriorityParams(rtol=1e-9, atol=1e-12, damping_epsilon=0.5, damping_max=0.3)
# Levenberg-Marquardt damping on every level (the kernels switch it on where a level overshoots).
LM = PriorityParams(rtol=1e-9, atol=1e-12, lm=0.5)


@st.composite
def problems(draw):
    """B frames, n unknowns, 1-4 levels of random (sometimes rank-deficient) rows and masks."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    B = draw(st.integers(1, 3))
    n = draw(st.integers(3, 12))
    n_levels = draw(st.integers(1, 4))
    levels = []
    for _ in range(n_levels):
        m = draw(st.integers(1, 5))
        J = rng.normal(size=(B, m, n))
        kind = draw(st.sampled_from(["full", "repeat", "zero", "scaled"]))
        if kind == "repeat" and m > 1:  # dependent rows inside the level
            J[:, -1] = J[:, 0] * 2.0
        elif kind == "zero":  # an inactive constraint: all-zero rows
            J[:, 0] = 0.0
        elif kind == "scaled":
            J *= 10.0 ** rng.uniform(-2, 2)
        recruited = rng.random(n) < 0.75
        recruited[rng.integers(n)] = True
        levels.append(Level(J, rng.normal(size=(B, m)), recruited))
    preserve = rng.normal(size=(B, n)) if draw(st.booleans()) else None
    return levels, preserve


def reference_step(levels, preserve, gain=1.0):
    """Independent strict-priority solution, frame by frame: level k's update is the minimum-norm
    least-squares solution inside {u supported on its recruited columns, A_<k u = 0}."""
    B, n = levels[0].J.shape[0], levels[0].J.shape[2]
    out = np.zeros((B, n))
    for b in range(B):
        dt = np.zeros(n)
        higher = []
        for lv in levels:
            S = np.flatnonzero(lv.recruited)
            Z = null_space(np.vstack(higher)[:, S], rcond=RCOND) if higher else np.eye(S.size)
            if Z.shape[1]:
                y = lstsq(lv.J[b][:, S] @ Z, lv.e[b] - lv.J[b] @ dt, cond=RCOND)[0]
                dt[S] += Z @ y
            higher.append(lv.J[b])
        if preserve is not None:
            Z = null_space(np.vstack(higher), rcond=RCOND)
            dt += Z @ (Z.T @ (gain * preserve[b]))
        out[b] = dt
    return out


@settings(max_examples=60, deadline=None)
@given(problems())
def test_each_level_is_the_least_squares_optimum_left_free_by_the_levels_above(problem):
    levels, preserve = problem
    d = prioritized_step(levels, params=EXACT, preserve_error=preserve)
    np.testing.assert_allclose(d, reference_step(levels, preserve), atol=1e-7, rtol=1e-7)


@settings(max_examples=60, deadline=None)
@given(problems(), st.integers(0, 2**32 - 1))
def test_adding_lower_levels_never_changes_what_a_higher_level_achieves(problem, seed):
    levels, preserve = problem
    rng = np.random.default_rng(seed)
    B, n = levels[0].J.shape[0], levels[0].J.shape[2]
    extra = [
        Level(rng.normal(size=(B, 3, n)) * 5, rng.normal(size=(B, 3)) * 5, rng.random(n) < 0.9)
        for _ in range(2)
    ]
    for params in (EXACT, DAMPED, LM):
        alone = prioritized_step(levels, params=params)
        more = prioritized_step(levels + extra, params=params, preserve_error=preserve)
        for lv in levels:  # every original level gets exactly what it got before
            assert_same_achieved(lv, more, alone)


@settings(max_examples=60, deadline=None)
@given(problems(), st.integers(0, 2**32 - 1))
def test_a_pulled_level_never_moves_a_higher_one_and_a_weightless_pull_is_no_pull(problem, seed):
    # The pull of SolverSettings.pop_pull on levels below the first: the first level gets
    # exactly what it got without it; a pull of weight 0 is the plain step, bit for bit.
    levels, preserve = problem
    rng = np.random.default_rng(seed)
    to = rng.normal(size=levels[0].J.shape[::2])  # (B, n)
    weights = np.concatenate([[0.0], rng.uniform(0.1, 10.0, size=len(levels) - 1)])
    for params in (EXACT, DAMPED, LM):
        plain = prioritized_step(levels, params=params, preserve_error=preserve)
        pulled = prioritized_step(
            levels, params=params, preserve_error=preserve, pull=(to, 30.0, weights)
        )
        assert_same_achieved(levels[0], pulled, plain)
        none = prioritized_step(
            levels, params=params, preserve_error=preserve, pull=(to, 30.0, 0 * weights)
        )
        np.testing.assert_array_equal(none, plain)


def test_a_pulled_one_row_level_takes_the_closed_form_step():
    # One row j (1, n), error r, pull offset a, weight w, gain g: along v = j / |j| (σ = |j|)
    # the step is (σ r + μ v·a) / (σ² + μ) v, μ = g w² / (w + σ²); nothing off v.
    rng = np.random.default_rng(11)
    n = 4
    j = rng.normal(size=(1, 1, n))
    r = np.array([[0.7]])
    a = rng.normal(size=(1, n))
    g, w = 30.0, 0.5
    level = Level(j, r, np.ones(n, dtype=bool))
    got = prioritized_step([level], params=EXACT, pull=(a, g, [w]))[0]
    sigma = np.linalg.norm(j)
    v = j[0, 0] / sigma
    mu = g * w * w / (w + sigma**2)
    want = (sigma * r[0, 0] + mu * v @ a[0]) / (sigma**2 + mu) * v
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    plain = prioritized_step([level], params=EXACT)[0]
    np.testing.assert_allclose(plain, r[0, 0] / sigma * v, rtol=1e-10)


@settings(max_examples=40, deadline=None)
@given(problems())
def test_updates_stay_in_recruited_columns_and_fixed_columns_stay(problem):
    levels, _ = problem
    B, n = levels[0].J.shape[0], levels[0].J.shape[2]
    rng = np.random.default_rng(n)
    free = rng.random((B, n)) < 0.7
    start = np.where(free, 0.0, rng.normal(size=(B, n)))
    d = prioritized_step(levels, params=EXACT, start=start, free=free)
    recruited_any = np.any([lv.recruited for lv in levels], axis=0)
    assert np.all(d[:, ~recruited_any] == start[:, ~recruited_any])
    assert np.all(d[~free] == start[~free])


def test_a_lower_level_never_moves_a_higher_one_through_columns_it_does_not_recruit():
    """Level 1 recruits column 0 only but is also moved by column 1; level 2 recruits column 1:
    it may only use column 1 where level 1 does not see it (here: not at all)."""
    J1 = np.array([[[1.0, 1.0, 0.0]]])
    J2 = np.array([[[0.0, 1.0, 1.0]]])
    levels = [
        Level(J1, np.array([[0.5]]), np.array([True, False, False])),
        Level(J2, np.array([[2.0]]), np.array([False, True, True])),
    ]
    d = prioritized_step(levels, params=EXACT)
    assert abs(d[0, 1]) < 1e-12  # column 1 would disturb level 1
    np.testing.assert_allclose(J1[0] @ d[0], [0.5])
    np.testing.assert_allclose(J2[0] @ d[0], [2.0])  # met through column 2


def test_orthonormal_rows_span_the_row_space_and_drop_dependent_rows():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 6, 9))
    A[:, 3] = A[:, 0] - 2 * A[:, 1]  # dependent
    A[:, 4] = 0.0  # absent
    N = orthonormal_rows(A, rtol=1e-9)
    for b in range(5):
        G = N[b] @ N[b].T
        kept = np.diag(G) > 0.5
        assert kept.tolist() == [True, True, True, False, False, True]
        np.testing.assert_allclose(G, np.diag(kept.astype(float)), atol=1e-13)
        # I - NᵀN is the projector onto null(A).
        Z = null_space(A[b])
        P = np.eye(9) - N[b].T @ N[b]
        np.testing.assert_allclose(P, Z @ Z.T, atol=1e-12)


def test_damping_switches_on_only_near_a_singularity():
    J = np.array([[[1.0, 0.0], [0.0, 1e-3]]])
    e = np.array([[1.0, 1.0]])
    lv = [Level(J, e, np.array([True, True]))]
    params = PriorityParams(rtol=1e-9, damping_epsilon=0.1, damping_max=0.1)
    d = prioritized_step(lv, params=params)
    assert d[0, 1] < 1.0  # the near-singular direction is damped (undamped: 1000)
    assert abs(d[0, 0] - 1.0 / (1.0 + 0.01 * (1 - 1e-4))) < 1e-9  # λ² from σ_min = 1e-3
    well = [Level(np.eye(2)[None], e, np.array([True, True]))]
    np.testing.assert_allclose(prioritized_step(well, params=params), e)  # σ = 1 > ε: exact


def test_levenberg_marquardt_damping_grows_with_the_levels_error():
    # One level, J = I: the undamped step is e; with λ² = lm |e|² it is e / (1 + lm |e|²).
    J = np.eye(2)[None]
    for e in (np.array([[1.0, 1.0]]), np.array([[3.0, -4.0]])):
        d = prioritized_step([Level(J, e, np.array([True, True]))], params=LM)
        np.testing.assert_allclose(d, e / (1.0 + 0.5 * (e * e).sum()), rtol=1e-12)
