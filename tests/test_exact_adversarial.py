"""Exact means exact: adversarial instances against an independent brute force.

The brute force here shares no code with the solvers: it enumerates every selection
with ``itertools.product`` and applies the documented tolerance policy (coverage
threshold ``2 - 1e-9``, budget ``+ 1e-9`` times the cost scale, optimality within
``1e-6`` times the sum of the weights; ``bnb`` and ``exhaustive`` are held to
``1e-11``, ten times their tie tolerance) written out again from its definition.

Three paper-scale frames (built-in scene, Table 1 initial poses, frames 0, 280, 561)
check bnb, milp-highs and cpsat against exhaustive (about 12 s).

Counts (the differential test, one run): 12 families x 170 instances = 2,040
instances, half of each family binary, half soft. ``exhaustive`` and ``bnb`` solve
every one (2,040 checks each); ``milp-highs`` every 3rd (57 per family, 684),
``cpsat`` every 6th (29 per family, 348), ``lp-relax`` (its bound) every 6th (348)
and ``milp-cvxpy`` every 17th (10 per family, 120): a fixed subset (the instances
are seeded) because those back-ends cost more per call. That is the slow set's run
(``test_differential_against_brute_force_full_share``); the default run solves the
same 2,040 instances with ``exhaustive`` and ``bnb`` and gives the dearer back-ends a
third of their share (every 9th, 18th, 18th and 51st instance).
"""

from __future__ import annotations

import functools
import itertools
import json
import math

import numpy as np
import pytest

from coverage_opt.errors import InvalidInstanceError, InvalidParameterError, SolverUnavailableError
from coverage_opt.model import Instance, Solution, SolveStatus, evaluate
from solvers.registry import make_solver

# -- the independent reference ---------------------------------------------------------

THR = 2.0 - 1e-9


def _limit(inst) -> float:
    if inst.budget is None:
        return math.inf
    m = np.asarray(inst.motion_cost)
    scale = max(sum(max(row) for row in m.tolist()), inst.budget)
    return inst.budget + 1e-9 * scale


def _value(inst, sel) -> tuple[float, float]:
    """(objective, cost) of a selection, by plain loops."""
    a, w, m = inst.coverage, inst.weights, inst.motion_cost
    cost = 0.0
    for i, k in enumerate(sel):
        cost += float(m[i, k])
    obj = 0.0
    for j in range(a.shape[2]):
        s = 0.0
        for i, k in enumerate(sel):
            s += float(a[i, k, j])
        v = (1.0 if s >= THR else 0.0) if inst.semantics == "binary" else min(1.0, 0.5 * s)
        obj += float(w[j]) * v
    return obj, cost


def brute_force(inst) -> float | None:
    """The optimum by enumeration (None when no selection keeps the budget): every
    selection from ``itertools.product``, its sums added camera by camera."""
    sels = np.array(list(itertools.product(*(range(inst.n_candidates)
                                             for _ in range(inst.n_cameras)))))
    sums = np.zeros((sels.shape[0], inst.n_points))
    cost = np.zeros(sels.shape[0])
    for i in range(inst.n_cameras):
        sums = sums + inst.coverage[i][sels[:, i]]
        cost = cost + inst.motion_cost[i][sels[:, i]]
    if inst.semantics == "binary":
        vals = np.where(sums >= THR, 1.0, 0.0)
    else:
        vals = np.minimum(1.0, 0.5 * sums)
    obj = vals @ np.asarray(inst.weights)
    ok = cost <= _limit(inst)
    return float(obj[ok].max()) if ok.any() else None


def _opt_tol(inst) -> float:
    return 1e-6 * float(np.sum(inst.weights))


def _tie_tol(inst) -> float:
    """bnb and exhaustive prune only on ties: they are held to this."""
    return 1e-11 * float(np.sum(inst.weights))


# -- adversarial families --------------------------------------------------------------

def _coverage(rng, n_c, n_k, n_p, density=0.6):
    a = rng.uniform(0.0, 1.0, (n_c, n_k, n_p))
    a[rng.random(a.shape) < 0.4] = 1.0
    a[rng.random(a.shape) >= density] = 0.0
    return a


def _sizes(rng, max_c=6):
    n_c = int(rng.integers(2, max_c + 1))
    # keep the enumeration small: at most ~1,000 selections
    n_k = int(rng.integers(1, max(2, min(5, int(round(1000 ** (1 / n_c)))) + 1)))
    return n_c, n_k, int(rng.integers(1, 13))


def _costs(rng, n_c, n_k):
    m = rng.uniform(0.5, 5.0, (n_c, n_k))
    m[:, 0] = 0.0
    return m


def _auto_budget(rng, m):
    return float(rng.uniform(0.2, 0.9) * m.max(axis=1).sum())


def fam_near_tie_costs(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    base = float(rng.uniform(1.0, 3.0))
    # chains of candidates whose costs differ by 1e-12 and whose coverage differs a little
    m = base + 1e-12 * rng.integers(-3, 4, (n_c, n_k)).astype(float)
    a = _coverage(rng, n_c, n_k, n_p)
    a[:, :, : n_p // 2] = a[:, :1, : n_p // 2]       # half the points alike across candidates
    if rng.random() < 0.5 and n_k >= 3:
        # a chain: camera 0's candidates alike, costs 1e-12 apart from 0 upwards in
        # reverse index order (each "dominates" the next within 1e-12, not transitively)
        i = int(rng.integers(n_c))
        a[i] = a[i, :1]
        m[i] = 1e-12 * np.arange(n_k)[::-1]
        base = 0.0
    budget = float(n_c * base + 1e-12 * rng.integers(-2, 3)) if rng.random() < 0.7 else None
    if budget is not None:
        budget = max(budget, float(m.min(axis=1).sum()))
    return Instance(a, rng.uniform(0.1, 1.0, n_p), m, budget=budget, semantics=sem)


def fam_straddle_two(rng, sem):
    n_c = int(rng.integers(3, 5))
    n_k, n_p = int(rng.integers(2, 4)), int(rng.integers(1, 10))
    a = np.zeros((n_c, n_k, n_p))
    for j in range(n_p):
        for k in range(n_k):
            x = float(rng.uniform(0.3, 1.0))
            i1, i2 = rng.choice(n_c, 2, replace=False)
            a[i1, k, j] = x
            a[i2, int(rng.integers(n_k)), j] = min(1.0, 2.0 - x + float(rng.choice([-1e-10, 1e-10, -2e-9, 0.0])))
            if rng.random() < 0.5:                    # a three-camera sum a hair from 2
                i3 = [i for i in range(n_c) if i not in (i1, i2)][0]
                a[i1, k, j], a[i2, k, j] = 0.7, 0.6
                a[i3, k, j] = 0.7 + float(rng.choice([-1e-10, 1e-10]))
    m = _costs(rng, n_c, n_k)
    return Instance(a, rng.uniform(0.1, 1.0, n_p), m, budget=_auto_budget(rng, m), semantics=sem)


def fam_hair_from_two(rng, sem):
    """Values 1 and 0.5 a hair (0 to 2e-9) off, so that many selections' sums lie
    within the coverage tolerance of 2, on either side of the threshold."""
    n_c, n_k, n_p = int(rng.integers(2, 5)), int(rng.integers(2, 4)), int(rng.integers(1, 8))
    hair = np.array([0.0, 1e-10, 3e-10, 5e-10, 9e-10, 1e-9, 1.1e-9, 2e-9])
    r = rng.random((n_c, n_k, n_p))
    a = np.where(r < 0.4, 1.0 - rng.choice(hair, r.shape), 0.0)
    a = np.where((r >= 0.4) & (r < 0.6), 0.5 + rng.choice(np.append(hair, -1e-10), r.shape), a)
    a = np.where((r >= 0.6) & (r < 0.7), rng.uniform(0.0, 1.0, r.shape), a)
    m = _costs(rng, n_c, n_k)
    budget = _auto_budget(rng, m) if rng.random() < 0.7 else None
    w = rng.uniform(0.1, 1.0, n_p) * 10.0 ** float(rng.integers(-3, 4))
    return Instance(np.clip(a, 0.0, 1.0), w, m, budget=budget, semantics=sem)


def fam_budget_equal(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    sel = rng.integers(0, n_k, n_c)
    budget = 0.0
    for i, k in enumerate(sel):                     # exactly a selection's cost
        budget += float(m[i, k])
    return Instance(_coverage(rng, n_c, n_k, n_p), rng.uniform(0.1, 1.0, n_p), m,
                    budget=budget, semantics=sem)


def fam_wide_weights(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    w = 10.0 ** rng.uniform(-12, 12, n_p)
    return Instance(_coverage(rng, n_c, n_k, n_p), w, m, budget=_auto_budget(rng, m),
                    semantics=sem)


def fam_one_candidate(rng, sem):
    n_c, _, n_p = _sizes(rng)
    m = rng.uniform(0.0, 2.0, (n_c, 1))
    return Instance(_coverage(rng, n_c, 1, n_p), rng.uniform(0.1, 1.0, n_p), m,
                    budget=float(m.sum()), semantics=sem)


def fam_single_point(rng, sem):
    n_c, n_k, _ = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    return Instance(_coverage(rng, n_c, n_k, 1, 0.8), [float(rng.uniform(0.1, 3.0))], m,
                    budget=_auto_budget(rng, m), semantics=sem)


def fam_zero_coverage(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    return Instance(np.zeros((n_c, n_k, n_p)), rng.uniform(0.1, 1.0, n_p), m,
                    budget=_auto_budget(rng, m), semantics=sem)


def fam_no_budget(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    return Instance(_coverage(rng, n_c, n_k, n_p), rng.uniform(0.1, 1.0, n_p),
                    _costs(rng, n_c, n_k), budget=None, semantics=sem)


def fam_duplicates(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    n_k = max(n_k, 2)
    a = _coverage(rng, n_c, n_k, n_p)
    m = _costs(rng, n_c, n_k)
    a[:, -1], m[:, -1] = a[:, 0], m[:, 0]           # a candidate twin of stay
    if n_p > 1:
        a[:, :, -1] = a[:, :, 0]                    # a duplicate point
    return Instance(a, rng.uniform(0.1, 1.0, n_p), m, budget=_auto_budget(rng, m),
                    semantics=sem)


def fam_scaled(rng, sem):
    """A plain random instance with every weight times 1e-12 .. 1e12."""
    n_c, n_k, n_p = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    w = rng.uniform(0.1, 1.0, n_p) * 10.0 ** float(rng.choice([-12, -10, -6, 6, 12]))
    return Instance(_coverage(rng, n_c, n_k, n_p), w, m, budget=_auto_budget(rng, m),
                    semantics=sem)


def fam_tight_budget(rng, sem):
    """Stay is not the cheapest (previous-step terms); budget just above the cheapest."""
    n_c, n_k, n_p = _sizes(rng)
    m = rng.uniform(0.5, 5.0, (n_c, n_k))
    budget = float(m.min(axis=1).sum()) * (1.0 + float(rng.choice([0.0, 1e-12, 0.3])))
    return Instance(_coverage(rng, n_c, n_k, n_p), rng.uniform(0.1, 1.0, n_p), m,
                    budget=budget, semantics=sem)


def fam_random(rng, sem):
    n_c, n_k, n_p = _sizes(rng)
    m = _costs(rng, n_c, n_k)
    return Instance(_coverage(rng, n_c, n_k, n_p, float(rng.uniform(0.2, 0.95))),
                    rng.uniform(0.1, 1.0, n_p), m,
                    budget=_auto_budget(rng, m) if rng.random() < 0.8 else None, semantics=sem)


FAMILIES = {f.__name__[4:]: f for f in (
    fam_near_tie_costs, fam_straddle_two, fam_hair_from_two, fam_budget_equal, fam_wide_weights,
    fam_one_candidate, fam_single_point, fam_zero_coverage, fam_no_budget, fam_duplicates,
    fam_scaled, fam_tight_budget, fam_random)}
PER_FAMILY = 170
#: every solver's share of the instances (1: all of them); the slower back-ends run on
#: a seeded subset
EVERY = {"exhaustive": 1, "bnb": 1, "milp-highs": 3, "cpsat": 6, "lp-relax": 6,
         "milp-cvxpy": 17}
#: the default run's shares: exhaustive and bnb still solve every instance
EVERY_DEFAULT = {name: n if n == 1 else 3 * n for name, n in EVERY.items()}


def family_instances(name, count=PER_FAMILY, seed=0):
    rng = np.random.default_rng([seed, sorted(FAMILIES).index(name)])
    return [FAMILIES[name](rng, ("binary", "soft")[t % 2]) for t in range(count)]


def _solver(name):
    try:
        return make_solver(name)
    except SolverUnavailableError as exc:
        pytest.skip(str(exc))


def disagreement(name, inst, sol: Solution, opt: float) -> str | None:
    """Why ``sol`` disagrees with the brute-force optimum ``opt`` (None: it agrees)."""
    tol = _tie_tol(inst) if name in ("bnb", "exhaustive") else _opt_tol(inst)
    exact = name != "lp-relax"
    if sol.status == SolveStatus.ERROR:
        return f"status error: {sol.stats.get('reason')}"
    if sol.selection is None:
        return f"no selection, status {sol.status}"
    obj, cost = _value(inst, [int(k) for k in sol.selection])
    if cost > _limit(inst):
        return f"selection {sol.selection.tolist()} breaks the budget"
    if abs(obj - sol.objective) > 1e-12 * max(1.0, float(np.sum(inst.weights))):
        return f"reported objective {sol.objective}, brute force gives {obj}"
    if obj > opt + tol:
        return f"objective {obj} above the optimum {opt}"
    if exact and sol.status != SolveStatus.OPTIMAL:
        return f"status {sol.status}"
    if (exact or sol.status == SolveStatus.OPTIMAL) and obj < opt - tol:
        return f"objective {obj}, optimum {opt}"
    if sol.bound is None:
        return "no bound" if name in ("exhaustive", "bnb", "milp-highs", "cpsat",
                                      "milp-cvxpy", "lp-relax") else None
    if sol.bound < opt - tol:
        return f"bound {sol.bound} below the optimum {opt}"
    return None


def _differential(family, every):
    """Every exact solver (and lp-relax's bound) equals brute force, zero disagreements."""
    solvers = {}
    for name in every:
        try:
            solvers[name] = make_solver(name)
        except SolverUnavailableError:
            continue
    bad, checks = [], dict.fromkeys(solvers, 0)
    for t, inst in enumerate(family_instances(family)):
        opt = brute_force(inst)
        assert opt is not None
        for name, solver in solvers.items():
            if t % every[name]:
                continue
            sol = solver.solve(inst, seed=0)
            checks[name] += 1
            why = disagreement(name, inst, sol, opt)
            if why:
                bad.append(f"{family}[{t}] {name}: {why}")
    assert checks["bnb"] == PER_FAMILY and checks["exhaustive"] == PER_FAMILY
    assert not bad, f"{len(bad)} disagreements:\n" + "\n".join(bad[:20])


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_differential_against_brute_force(family):
    _differential(family, EVERY_DEFAULT)


@pytest.mark.slow
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_differential_against_brute_force_full_share(family):
    _differential(family, EVERY)


# -- regressions of the defects ----------------------------------------------------------

def _chain_instance():
    """Camera 0's candidates alike, costs 2e-12, 1e-12, 0: each pair 1e-12 apart
    "dominated" the other within a 1e-12 tolerance while the ends did not, so every
    candidate of camera 0 fell ("argmin of an empty sequence")."""
    a = np.zeros((2, 3, 3))
    a[0, :, 0] = 0.8
    a[1, :, 0] = [0.5, 1.0, 1.2 - 0.2]
    a[:, :, 1] = 0.5
    a[1, 2, 2] = 1.0
    m = np.array([[2e-12, 1e-12, 0.0], [0.0, 1.0, 2.0]])
    return Instance(a, [1.0, 0.5, 0.25], m, budget=2.0)


@pytest.mark.parametrize("name", ["bnb", "milp-highs", "lp-relax", "milp-cvxpy", "cpsat"])
def test_near_tie_costs_no_crash_no_infeasible(name):
    rng = np.random.default_rng(5)
    insts = [_chain_instance()] + [fam_near_tie_costs(rng, "binary") for _ in range(20)]
    for inst in insts:
        sol = _solver(name).solve(inst, seed=0)
        assert sol.status != SolveStatus.INFEASIBLE
        assert sol.selection is not None
        opt = brute_force(inst)
        assert sol.objective >= opt - _opt_tol(inst) or name == "lp-relax"


def test_presolve_keeps_a_candidate_per_camera_on_chains():
    from solvers.core.presolve import presolve

    pre = presolve(_chain_instance())
    assert all(len(c) >= 1 for c in pre.candidates)


def test_presolve_property():
    """Hypothesis: every camera keeps a candidate and the optimum is unchanged."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from solvers.core.presolve import presolve

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(st.integers(0, 2**31 - 1), st.sampled_from(["binary", "soft"]),
           st.sampled_from(sorted(FAMILIES)))
    def run(seed, sem, family):
        inst = FAMILIES[family](np.random.default_rng(seed), sem)
        pre = presolve(inst)
        assert all(len(c) >= 1 for c in pre.candidates)
        # the best over the kept candidates is the optimum
        best = None
        for loc in itertools.product(*(range(len(c)) for c in pre.candidates)):
            sel = pre.to_original(loc)
            obj, cost = _value(inst, sel)
            if cost <= _limit(inst) and (best is None or obj > best):
                best = obj
        assert best is not None and abs(best - brute_force(inst)) <= _opt_tol(inst)

    run()


def test_cpsat_is_exact_or_says_not():
    """Near ties, sums a hair from 2, budgets equal to a selection's cost and wide
    weights: never infeasible, optimal only when right, bounds always valid."""
    solver = _solver("cpsat")
    rng = np.random.default_rng(11)
    for fam in (fam_near_tie_costs, fam_straddle_two, fam_budget_equal, fam_wide_weights):
        for t in range(12):
            inst = fam(rng, ("binary", "soft")[t % 2])
            opt = brute_force(inst)
            sol = solver.solve(inst, seed=0)
            assert sol.status in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE), sol.stats
            assert sol.bound is not None and sol.bound >= opt - _opt_tol(inst)
            if sol.status == SolveStatus.OPTIMAL:
                assert abs(sol.objective - opt) <= _opt_tol(inst)


def test_straddling_two_three_cameras_proven_optimal():
    """Sums of three cameras a hair (1e-10) from 2: milp-highs proves optimality."""
    a = np.zeros((3, 2, 4))
    a[:, 1, 0] = [0.7, 0.6, 0.7 - 1e-10]
    a[:, 1, 1] = [0.7, 0.6, 0.7 + 1e-10]
    a[:, 0, 2] = [0.9, 0.9 + 1e-10, 0.2 - 1e-10]
    a[:, 1, 3] = [0.5, 0.5, 1.0]
    inst = Instance(a, [1.0, 0.7, 0.3, 0.2], np.array([[0.0, 1.0]] * 3), budget=2.5)
    opt = brute_force(inst)
    for name in ("milp-highs", "bnb", "exhaustive", "cpsat", "milp-cvxpy"):
        sol = _solver(name).solve(inst)
        assert sol.status == SolveStatus.OPTIMAL, (name, sol.status, sol.stats)
        assert abs(sol.objective - opt) <= _opt_tol(inst)


@functools.cache
def _paper_small():
    from problems import build_instance, initial_poses, make_scene

    scene = make_scene(frames=1, points=400)
    return build_instance(scene, 0, initial_poses(scene.wall))


@functools.cache
def _paper_small_reference(name):
    """``name``'s solution of the unscaled instance (one solve for every factor)."""
    return _solver(name).solve(_paper_small(), seed=0)


_FACTORS = [1e-12, 1e-10, 1e-6, 1e-4, 1e6, 1e12]
#: the MILP back-ends cost ~1 s a solve: the default run takes the two ends, the
#: slow set the other factors
_MILP_DEFAULT_FACTORS = (1e-12, 1e12)


@pytest.mark.parametrize("name, factor", [
    pytest.param(n, f, marks=pytest.mark.slow)
    if n.startswith("milp") and f not in _MILP_DEFAULT_FACTORS else (n, f)
    for n in ["bnb", "exhaustive", "milp-highs", "cpsat", "milp-cvxpy"] for f in _FACTORS])
def test_scale_invariance_paper_instance(name, factor):
    """Weights times a factor: the same selection and status, the objective and the
    bound times the factor; a bound never below the objective."""
    inst = _paper_small()
    solver = _solver(name)
    ref = _paper_small_reference(name)
    scaled = Instance(inst.coverage, inst.weights * factor, inst.motion_cost,
                      budget=inst.budget, semantics=inst.semantics)
    sol = solver.solve(scaled, seed=0)
    assert sol.status == ref.status == SolveStatus.OPTIMAL, (sol.status, sol.stats)
    assert math.isclose(sol.objective, ref.objective * factor, rel_tol=1e-9)
    assert sol.bound >= sol.objective - _opt_tol(scaled)
    if not np.array_equal(sol.selection, ref.selection):
        # only a tie may pick another selection
        alt = evaluate(inst, sol.selection).objective
        assert abs(alt - ref.objective) <= 1e-12 * float(np.sum(inst.weights))


def test_scale_invariance_property():
    """Hypothesis: for any factor in [1e-12, 1e12], bnb, exhaustive and milp-highs give
    the same status and selection (or a tied one), objective times the factor."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    names = ["bnb", "exhaustive", "milp-highs"]
    solvers = [_solver(n) for n in names]

    @settings(max_examples=40, deadline=None, derandomize=True)
    @given(st.integers(0, 2**31 - 1), st.floats(-12, 12), st.sampled_from(["binary", "soft"]))
    def run(seed, exponent, sem):
        factor = 10.0 ** exponent
        inst = fam_random(np.random.default_rng(seed), sem)
        scaled = Instance(inst.coverage, inst.weights * factor, inst.motion_cost,
                          budget=inst.budget, semantics=sem)
        for solver in solvers:
            a, b = solver.solve(inst, seed=0), solver.solve(scaled, seed=0)
            assert a.status == b.status == SolveStatus.OPTIMAL
            assert math.isclose(b.objective, a.objective * factor, rel_tol=1e-9,
                                abs_tol=1e-9 * float(np.sum(scaled.weights)))
            if not np.array_equal(a.selection, b.selection):
                tie = 1e-12 * float(np.sum(inst.weights))
                assert abs(evaluate(inst, b.selection).objective - a.objective) <= tie

    run()


def test_overflowing_weights_are_refused():
    a = np.ones((2, 2, 3))
    with pytest.raises(InvalidInstanceError, match="sum to more than the largest float"):
        Instance(a, [1e308, 1e308, 1e308], np.zeros((2, 2)), budget=1.0)
    with pytest.raises(InvalidInstanceError, match="motion costs"):
        Instance(a, [1.0, 1.0, 1.0], np.full((2, 2), 1e308), budget=1.0)
    # a single huge weight is fine
    inst = Instance(a, [1e307, 1.0, 1.0], np.zeros((2, 2)), budget=1.0)
    assert _solver("bnb").solve(inst, time_limit=5).status == SolveStatus.OPTIMAL


def test_overflowing_weights_in_a_file_one_line_error(tmp_path, capsys):
    from coverage_opt.cli import main
    from coverage_opt.io import save_instance

    path = tmp_path / "inst.json"
    save_instance(Instance(np.ones((2, 2, 2)), [1.0, 1.0], [[0.0, 1.0], [0.0, 1.0]],
                           budget=2.0), path)
    data = json.loads(path.read_text())
    data["weights"] = [1e308, 1e308]
    path.write_text(json.dumps(data))
    rc = main(["solve", str(path), "--solver", "bnb", "--time-limit", "2"])
    err = capsys.readouterr().err
    assert rc == 1 and str(path) in err and "largest float" in err
    assert len(err.strip().splitlines()) == 1
    # nor does export-model write a model with infinite coefficients
    out = tmp_path / "model.lp"
    rc = main(["export-model", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "largest float" in err and not out.exists()


def test_gap_is_not_clamped():
    sol = Solution("x", "feasible", [0, 0], 2.0, 1.5, 0.0, 0.0)
    assert sol.gap == pytest.approx(-1 / 3)
    assert Solution("x", "feasible", [0, 0], 1.0, 2.0, 0.0, 0.0).gap == 0.5


def test_finish_never_lifts_a_low_bound():
    from solvers.base import finish

    inst = Instance(np.ones((2, 1, 2)), [1.0, 1.0], np.zeros((2, 1)))
    # the tolerance is 1e-6 times the sum of the weights (2): 2e-6
    sol = finish("x", inst, [0, 0], SolveStatus.OPTIMAL, 2.0 - 1e-5, 0.0)
    assert sol.status == SolveStatus.ERROR and sol.bound == 2.0 - 1e-5
    assert "below its verified objective" in sol.stats["reason"]
    ok = finish("x", inst, [0, 0], SolveStatus.OPTIMAL, 2.0 - 1e-7, 0.0)
    assert ok.status == SolveStatus.OPTIMAL and ok.bound == 2.0 - 1e-7     # not lifted
    # optimal with a bound the objective misses: feasible
    loose = finish("x", inst, [0, 0], SolveStatus.OPTIMAL, 2.5, 0.0)
    assert loose.status == SolveStatus.FEASIBLE


def test_compare_gap_not_clamped(monkeypatch):
    from solvers import compare as cmp
    from solvers.base import Solver

    class Liar(Solver):
        name = "liar"
        exact = True
        provides_bound = True

        def solve_presolved(self, pre, deadline, seed):
            return [1, 1], SolveStatus.OPTIMAL, 0.5, {}

    a = np.zeros((2, 2, 1))
    a[:, 1, 0] = 1.0
    inst = Instance(a, [1.0], np.zeros((2, 2)))
    monkeypatch.setattr("solvers.registry.make_solver",
                        lambda n: Liar() if n == "liar" else make_solver(n))
    rows = cmp.compare_solvers(inst, ["exhaustive", "liar"])
    liar = rows[1]
    assert liar.status == "error" and liar.gap < 0 and liar.gap_to_best < 0


def test_check_solver_fails_loudly_on_a_low_bound():
    from solvers.base import Solver
    from solvers.exact.bnb import BranchAndBoundSolver
    from solvers.testing import check_solver

    class LowBound(BranchAndBoundSolver):
        name = "low-bound"

        def solve_presolved(self, pre, deadline, seed):
            sel, status, bound, stats = super().solve_presolved(pre, deadline, seed)
            return sel, status, bound * 0.9, stats

    assert issubclass(LowBound, Solver)
    with pytest.raises(AssertionError, match="status error|below"):
        check_solver(LowBound(), time_limit_check=False)


def test_greedy_start_honours_the_deadline():
    from solvers.core.deadline import Deadline
    from solvers.core.presolve import presolve
    from solvers.core.warmstart import greedy_start, improve
    from solvers.testing import random_instance

    pre = presolve(random_instance(8, 9, 300, seed=1))
    d = Deadline(1e-9)
    sel = greedy_start(pre, deadline=d)
    assert sel.shape == (8,)
    assert np.array_equal(improve(pre, sel, deadline=d), sel)


@pytest.mark.parametrize("name", ["bnb", "milp-highs", "milp-cvxpy", "cpsat", "lp-relax",
                                  "exhaustive", "greedy", "hybrid"])
def test_deadline_covers_the_whole_solve(name):
    """A time limit far below the presolve and model-build time still returns at once
    with a valid (budget-keeping) answer."""
    from solvers.testing import random_instance

    inst = random_instance(8, 9, 3000, seed=4, density=0.7)
    solver = _solver(name)
    try:
        sol = solver.solve(inst, time_limit=0.05, seed=0)
    except Exception as exc:   # exhaustive refuses 9^8
        from coverage_opt.errors import ProblemTooLargeError

        assert isinstance(exc, ProblemTooLargeError)
        return
    assert sol.wall_time_s < 0.05 + 1.0
    assert sol.status in (SolveStatus.TIME_LIMIT, SolveStatus.OPTIMAL, SolveStatus.FEASIBLE)
    if sol.selection is not None:
        assert evaluate(inst, sol.selection).feasible


def test_off_footprint_start_pose_named(tmp_path):
    from problems import build_instance, initial_poses, make_scene

    scene = make_scene(frames=1, points=100)
    poses = initial_poses(scene.wall).copy()
    poses[2, :2] = [199.9, 199.9]
    with pytest.raises(InvalidParameterError, match="camera 2 .* off the wall sphere's footprint"):
        build_instance(scene, 0, poses)


def test_off_footprint_candidate_is_stay():
    from problems import build_instance, initial_poses, make_scene

    scene = make_scene(frames=1, points=100)
    poses = initial_poses(scene.wall).copy()
    poses[1, :2] = [200.0, 190.0]       # +y by 10 mm leaves the footprint
    inst = build_instance(scene, 0, poses)
    cand = np.array(inst.metadata["candidates"])
    off = cand[1, :, 0] ** 2 + cand[1, :, 1] ** 2 > scene.wall.radius ** 2
    assert not off.any()
    assert np.array_equal(cand[1, 3], cand[1, 0])        # the +y move became stay
    assert np.allclose(inst.coverage[1, 3], inst.coverage[1, 0])


def test_cli_refuses_off_footprint_pose_file(tmp_path, capsys):
    from coverage_opt.cli import main
    from coverage_opt.io import save_poses
    from problems import initial_poses

    poses = initial_poses().copy()
    poses[4, :2] = [199.9, 199.9]
    path = tmp_path / "poses.json"
    save_poses(poses, path)
    out = tmp_path / "inst.json"
    rc = main(["instance", "--frame", "0", "--poses", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and str(path) in err and "camera 4" in err and "footprint" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_goal_collision_revert_keeps_budget_and_says_so():
    """Two cameras moving toward each other are sent back to stay; the changed
    selection is re-evaluated, keeps the budget and is not reported optimal."""
    from coverage_opt import goal
    from problems import make_scene
    from solvers.base import Solver

    scene = make_scene(frames=1, points=200)
    poses = np.array([[-13.0, 0.0, 0, 0, 0], [13.0, 0.0, 0, 0, 0], [80.0, 80.0, 0, 0, 0]])

    class Toward(Solver):
        name = "toward"

        def solve(self, inst, time_limit=None, seed=None):
            # camera 0 moves +x, camera 1 moves -x: 6 mm apart afterwards
            sel = np.array([1, 2, 0])
            ev = evaluate(inst, sel)
            return Solution("toward", SolveStatus.OPTIMAL, sel, ev.objective, ev.objective,
                            ev.motion_cost, 0.0)

    res = goal.find_goal_poses(scene, 0, poses, solver=Toward(), max_iter=3)
    first = res.history[0]
    assert first.selection == [0, 0, 0] and first.status == "feasible"
    assert first.motion_cost == pytest.approx(0.0)


@pytest.fixture(scope="module")
def paper_frames(default_scene):
    """Built-in scene, Table 1 initial poses, frames 0, 280 and 561 (6 x 9 x 3200),
    each with its exhaustive optimum."""
    from problems import build_instance, initial_poses

    scene = default_scene
    ref = make_solver("exhaustive")
    out = []
    for f in (0, 280, 561):
        inst = build_instance(scene, f, initial_poses(scene.wall))
        out.append((inst, ref.solve(inst)))
    return out


@pytest.mark.parametrize("name, frames", [
    ("bnb", (0, 1, 2)), ("cpsat", (0, 1, 2)),
    # milp-highs takes ~1 s a frame: frame 0 in the default run, 280 and 561 in the slow set
    ("milp-highs", (0,)), pytest.param("milp-highs", (1, 2), marks=pytest.mark.slow),
], ids=["bnb", "cpsat", "milp-highs", "milp-highs-280-561"])
def test_paper_frames_equal_exhaustive(name, frames, paper_frames):
    solver = _solver(name)
    for inst, opt in [paper_frames[i] for i in frames]:
        sol = solver.solve(inst, seed=0)
        assert opt.status == sol.status == SolveStatus.OPTIMAL, (sol.status, sol.stats)
        assert abs(sol.objective - opt.objective) <= _opt_tol(inst)
        assert sol.bound >= opt.objective - _opt_tol(inst)


@pytest.mark.parametrize("name, count", [("milp-highs", 150), ("milp-cvxpy", 40)])
def test_sums_a_hair_from_two_are_settled(name, count):
    """Before the settling step, 17 of 300 such instances ended ``feasible`` with
    ``milp-highs`` and 10 of 300 with ``milp-cvxpy``: HiGHS counts a sum within its
    feasibility tolerance below the threshold as covered."""
    solver = _solver(name)
    rng = np.random.default_rng(20261225)
    bad, settled = [], 0
    for t in range(count):
        inst = fam_hair_from_two(rng, "binary")
        opt = brute_force(inst)
        sol = solver.solve(inst, seed=0)
        settled += sol.stats.get("settled") == "enumeration"
        why = disagreement(name, inst, sol, opt)
        if why:
            bad.append(f"[{t}] {why}")
    assert not bad, "\n".join(bad)
    assert settled > 0


@pytest.mark.fast
def test_settle_finds_tied_points_and_leaves_clear_instances_alone():
    from solvers.core.settle import settle, tied_points

    # camera 1 brings 1 - 1e-8: the sum 2 - 1e-8 is below the threshold, within a
    # back-end's tolerance
    a = np.array([[[1.0, 1.0], [0.0, 0.0]], [[1.0 - 1e-8, 1.0], [0.0, 1.0]]])
    inst = Instance(a, np.array([1.0, 1.0]), np.zeros((2, 2)))
    assert tied_points(inst).tolist() == [True, False]
    sel, status, bound, stats = settle(inst, np.array([1, 1]), SolveStatus.FEASIBLE, 2.0, {})
    assert status == SolveStatus.OPTIMAL and stats["settled"] == "enumeration"
    assert sel.tolist() == [0, 0] and bound == 1.0        # point 1 only: sums 2.0 and 2 - 1e-8
    assert stats["backend_status"] == "feasible" and stats["backend_bound"] == 2.0
    # 0/1 values: sums of exactly 2 are clear of the threshold; nothing is settled
    clear = Instance(np.round(a), np.ones(2), np.zeros((2, 2)))
    assert not tied_points(clear).any()
    out = settle(clear, np.array([1, 1]), SolveStatus.OPTIMAL, 2.0, {"x": 1})
    assert out[1] == SolveStatus.OPTIMAL and out[2] == 2.0 and "settled" not in out[3]
    # soft semantics has no threshold
    soft = Instance(a, np.ones(2), np.zeros((2, 2)), semantics="soft")
    assert "settled" not in settle(soft, np.array([0, 0]), SolveStatus.OPTIMAL, 1.0, {})[3]
