"""Satisficing target allocation (paper section 2.2; Beard, McLain, Goodrich & Anderson 2002).

Single-UAV manager (per UAV ``i`` over the targets ``j`` it may attack):

* raw selectability (benefit) ``s_ij = w_kill * pk_ij * value_j + w_eff * eff_ij``;
* raw rejectability (cost) ``r_ij = w_len * L_ij / max_j L_ij + w_path * T_ij / max_j T_ij
  + w_attack * A_ij / max_j A_ij`` -- path length ``L`` [m] and path threat ``T`` (exposure,
  [m]) from the planner, attack threat ``A`` [0..1]; each term is scaled by the UAV's own
  largest value so the weights are unit-free;
* normalised over the UAV's feasible targets: ``S_ij = s_ij / sum_j s_ij``,
  ``R_ij = r_ij / sum_j r_ij`` (probability-like mass functions as in Beard et al.);
* satisficing set ``Sigma_i = {j : S_ij >= b * R_ij}`` with boldness ``b``.

Multi-UAV allocator: choose ``x_ij in {0, 1}`` on satisficing, feasible pairs maximising
``sum u_ij x_ij`` with ``u_ij = S_ij - b R_ij`` (>= 0 on the satisficing set) subject to
munitions ``sum_j x_ij <= m_i`` and target demand ``sum_i x_ij <= k_j`` (or ``= k_j`` with
``demand_mode="exact"``). Feasibility folds in UAV-class / target-type compatibility and
range (route length <= the UAV's range). A UAV with several munitions attacks several
targets; each pair is costed independently (its own route from the UAV's position).

Exact solvers: this is a bipartite transportation problem, whose constraint matrix is
totally unimodular, so a vertex LP solution is integral (HiGHS dual simplex via
``scipy.optimize.linprog``); when every UAV has one munition or every target demands one
UAV, an expanded ``scipy.optimize.linear_sum_assignment`` is used instead. The
independent reference :func:`solve_milp` states the 0/1 programme to
``scipy.optimize.milp`` with explicit integrality. :func:`solve_greedy` is a fast heuristic
kept for comparison.

The same machinery assigns jammers (class A) to radars: :func:`radar_targets` turns radars
into targets that only class A may take, and ``pk`` becomes the jamming effectiveness.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InfeasibleAllocation, InvalidInput, PlanningError
from .threats import ThreatField


@dataclass(frozen=True)
class UAV:
    """A UAV as the allocator sees it.

    Parameters
    ----------
    id : name; uav_class : ``"A"`` (jammer) or ``"B"`` (striker) or any label.
    pos_enu_m : (3,) ENU [m]; heading_rad : paper heading [rad].
    munitions : targets it can attack (jammers: radars it can jam at once).
    range_m : remaining range (fuel) [m].
    rcs_m2 : radar cross-section [m^2] used for its path threat.
    """

    id: str
    uav_class: str
    pos_enu_m: Sequence[float]
    heading_rad: float = 0.0
    munitions: int = 1
    range_m: float = math.inf
    rcs_m2: float = 1.0


@dataclass(frozen=True)
class Target:
    """A target (or a radar to jam).

    Parameters
    ----------
    id : name; pos_enu_m : (3,) ENU [m] (aim point, at flight altitude for the planner).
    target_type : label, e.g. ``"ground"`` or ``"radar"``.
    value : military value [1].
    demand : UAVs it needs (k strikers).
    allowed_classes : UAV classes that may take it.
    """

    id: str
    pos_enu_m: Sequence[float]
    target_type: str = "ground"
    value: float = 1.0
    demand: int = 1
    allowed_classes: tuple[str, ...] = ("B",)


@dataclass(frozen=True)
class SatisficingWeights:
    """Weights of selectability/rejectability and the boldness ``b`` (all unit-free).

    Parameters
    ----------
    w_kill : float
        Weight of ``pk * value`` in the selectability [1].
    w_eff : float
        Weight of the attack efficiency in the selectability [1].
    w_len, w_path, w_attack : float
        Weights of the scaled path length, path threat and attack threat in the
        rejectability [1].
    boldness : float
        Boldness ``b``: a target is satisficing when ``S >= b R`` [1].
    """

    w_kill: float = 1.0
    w_eff: float = 0.5
    w_len: float = 1.0
    w_path: float = 1.0
    w_attack: float = 0.5
    boldness: float = 1.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (math.isfinite(v) and v >= 0.0):
                raise InvalidInput(f"SatisficingWeights.{k} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True, eq=False)
class AllocationProblem:
    """Pair parameters of an allocation, shape (n_uav, n_target) unless noted.

    Parameters
    ----------
    uav_ids : tuple of str, (n,)
        UAV names.
    target_ids : tuple of str, (m,)
        Target names.
    pk : ndarray
        Kill probability (or jamming effectiveness) [0..1].
    value : ndarray, (m,)
        Target value [1].
    attack_efficiency : ndarray
        Attack efficiency [0..1].
    path_length_m : ndarray
        Planner route length [m].
    path_threat : ndarray
        Route exposure (integral of the threat density) [m].
    attack_threat : ndarray
        Danger during the attack [0..1].
    feasible : ndarray of bool
        Class compatibility, range and a route exists.
    munitions : ndarray of int, (n,)
        Targets each UAV can attack (>= 0).
    demand : ndarray of int, (m,)
        UAVs each target needs (>= 0).
    """

    uav_ids: tuple[str, ...]
    target_ids: tuple[str, ...]
    pk: np.ndarray
    value: np.ndarray
    attack_efficiency: np.ndarray
    path_length_m: np.ndarray
    path_threat: np.ndarray
    attack_threat: np.ndarray
    feasible: np.ndarray
    munitions: np.ndarray
    demand: np.ndarray

    def __post_init__(self) -> None:
        n, m = len(self.uav_ids), len(self.target_ids)
        if n == 0:
            raise InvalidInput("allocation needs at least one UAV")
        if m == 0:
            raise InvalidInput("allocation needs at least one target (empty target list)")
        for name in ("pk", "attack_efficiency", "path_length_m", "path_threat", "attack_threat", "feasible"):
            a = np.asarray(getattr(self, name))
            if a.shape != (n, m):
                raise InvalidInput(f"AllocationProblem.{name} must have shape ({n}, {m}), got {a.shape}")
            object.__setattr__(self, name, a.astype(bool if name == "feasible" else float))
        for name in ("pk", "attack_efficiency", "path_length_m", "path_threat", "attack_threat"):
            a = getattr(self, name)
            fin = a[self.feasible]
            if not np.all(np.isfinite(fin)) or np.any(fin < 0):
                raise InvalidInput(f"AllocationProblem.{name} must be finite and >= 0 on feasible pairs")
        value = np.asarray(self.value, dtype=float).reshape(-1)
        if value.shape != (m,) or not np.all(np.isfinite(value)) or np.any(value < 0):
            raise InvalidInput(f"AllocationProblem.value must be ({m},) finite >= 0")
        object.__setattr__(self, "value", value)
        for name, size in (("munitions", n), ("demand", m)):
            a = np.asarray(getattr(self, name))
            if a.shape != (size,) or np.any(a < 0) or np.any(a != np.round(a)):
                raise InvalidInput(
                    f"AllocationProblem.{name} must be ({size},) non-negative integers, got {a!r}"
                )
            object.__setattr__(self, name, a.astype(int))


@dataclass(frozen=True, eq=False)
class SatisficingSets:
    """Per-UAV manager output (all (n, m) arrays).

    Parameters
    ----------
    S : ndarray
        Normalised selectability (each row sums to 1 over feasible targets) [1].
    R : ndarray
        Normalised rejectability [1].
    satisficing : ndarray of bool
        Satisficing mask ``S >= b R``.
    utility : ndarray
        ``u = S - b R`` on the satisficing set, 0 off it [1].
    boldness : float
        Boldness ``b`` used [1].
    """

    S: np.ndarray
    R: np.ndarray
    satisficing: np.ndarray
    utility: np.ndarray
    boldness: float


@dataclass(frozen=True, eq=False)
class Allocation:
    """Result of the global allocator.

    Parameters
    ----------
    x : ndarray of bool, (n, m)
        Assignment.
    pairs : list of (str, str)
        ``(uav_id, target_id)`` of the assigned pairs.
    objective : float
        Sum of the utilities of the assigned pairs [1].
    method : str
        Solver used (``"lsa"``, ``"lp"``, ``"milp"``, ``"greedy"``).
    sets : SatisficingSets or None
        The satisficing sets the allocation was solved on.
    """

    x: np.ndarray
    pairs: list[tuple[str, str]]
    objective: float
    method: str
    sets: SatisficingSets | None = field(default=None, repr=False)


# --------------------------------------------------------------------------- managers
def _scaled(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Divide each row by its largest value on ``mask`` (rows without a positive max -> 0)."""
    am = np.where(mask, a, 0.0)
    mx = am.max(axis=1, keepdims=True)
    return np.divide(am, mx, out=np.zeros_like(am), where=mx > 0)


def satisficing_sets(
    problem: AllocationProblem, weights: SatisficingWeights = SatisficingWeights()
) -> SatisficingSets:
    """Each UAV's selectability, rejectability and satisficing set (see module notes).

    Parameters
    ----------
    problem : AllocationProblem
        Pair parameters (lengths [m], exposures [m], probabilities [0..1]).
    weights : SatisficingWeights
        Weights and boldness [1].

    Returns
    -------
    SatisficingSets
        ``S``, ``R``, the satisficing mask and the utilities (n, m) [1].
    """
    f = problem.feasible
    s = weights.w_kill * problem.pk * problem.value[None, :] + weights.w_eff * problem.attack_efficiency
    s = np.where(f, s, 0.0)
    r = (
        weights.w_len * _scaled(problem.path_length_m, f)
        + weights.w_path * _scaled(problem.path_threat, f)
        + weights.w_attack * _scaled(problem.attack_threat, f)
    )
    r = np.where(f, r, 0.0)
    ssum = s.sum(axis=1, keepdims=True)
    rsum = r.sum(axis=1, keepdims=True)
    S = np.divide(s, ssum, out=np.zeros_like(s), where=ssum > 0)
    R = np.divide(r, rsum, out=np.zeros_like(r), where=rsum > 0)
    sat = f & (S >= weights.boldness * R) & (S > 0)
    u = np.where(sat, S - weights.boldness * R, 0.0)
    return SatisficingSets(S, R, sat, u, weights.boldness)


def candidate_sets(sets: SatisficingSets, k: int | None = None) -> list[list[int]]:
    """Per UAV, its satisficing targets ranked by its *own* benefit/cost ``S / R``.

    Ranking by target value alone would send every UAV to the same few targets; this ranking
    is what each manager offers the allocator.

    Parameters
    ----------
    sets : SatisficingSets
        Output of :func:`satisficing_sets`.
    k : int or None
        Keep at most ``k`` targets per UAV (best first); ``None`` keeps all.

    Returns
    -------
    list of list of int
        Target indices per UAV, best first.
    """
    out = []
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sets.R > 0, sets.S / sets.R, np.inf)
    for i in range(sets.S.shape[0]):
        js = np.nonzero(sets.satisficing[i])[0]
        js = js[np.lexsort((-sets.utility[i, js], -ratio[i, js]))]
        out.append(js[:k].tolist() if k is not None else js.tolist())
    return out


# --------------------------------------------------------------------------- solvers
def _check_caps(U: np.ndarray, allowed: np.ndarray, munitions, demand):
    U = np.asarray(U, dtype=float)
    if U.ndim != 2 or U.shape[0] == 0 or U.shape[1] == 0:
        raise InvalidInput(f"utility must be a non-empty 2-D array, got shape {U.shape}")
    n, m = U.shape
    allowed = np.ones((n, m), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    mun = np.ones(n, dtype=int) if munitions is None else np.asarray(munitions).astype(int)
    dem = np.ones(m, dtype=int) if demand is None else np.asarray(demand).astype(int)
    if allowed.shape != (n, m) or mun.shape != (n,) or dem.shape != (m,):
        raise InvalidInput("allowed (n, m), munitions (n,), demand (m,) shapes must match utility")
    if np.any(mun < 0) or np.any(dem < 0):
        raise InvalidInput("munitions and demand must be >= 0")
    if not np.all(np.isfinite(U[allowed])):
        raise InvalidInput("utility must be finite on allowed pairs")
    return U, allowed, mun, dem


def _pairs_objective(x, U):
    return float(np.sum(U[x]))


def solve_assignment(
    U, allowed=None, munitions=None, demand=None, *, demand_mode: str = "at_most", method: str = "auto"
) -> tuple[np.ndarray, float, str]:
    """Exact 0/1 allocation maximising ``sum U_ij x_ij``.

    Parameters
    ----------
    U : array_like, (n, m)
        Utility of each pair [1].
    allowed : array_like of bool, (n, m), optional
        Pairs that may be chosen (default all).
    munitions : array_like of int, (n,), optional
        Most targets per UAV (default 1).
    demand : array_like of int, (m,), optional
        UAVs per target (default 1).
    demand_mode : {"at_most", "exact"}
        ``sum_i x_ij <= k_j`` or ``= k_j``.
    method : {"auto", "lsa", "lp"}
        Solver.

    Returns
    -------
    x : ndarray of bool, (n, m)
        Assignment.
    objective : float
        ``sum U_ij x_ij`` [1].
    method : str
        Solver used.
    """
    U, allowed, mun, dem = _check_caps(U, allowed, munitions, demand)
    if demand_mode not in ("at_most", "exact"):
        raise InvalidInput(f"demand_mode must be 'at_most' or 'exact', got {demand_mode!r}")
    lsa_ok = demand_mode == "at_most" and (np.all(mun <= 1) or np.all(dem <= 1)) and np.all(U[allowed] >= 0)
    if method == "auto":
        method = "lsa" if lsa_ok else "lp"
    if method == "lsa":
        if not lsa_ok:
            raise InvalidInput("method 'lsa' needs at_most demand, unit munitions or unit demand, and U >= 0")
        return _solve_lsa(U, allowed, mun, dem)
    if method == "lp":
        return _solve_lp(U, allowed, mun, dem, demand_mode)
    raise InvalidInput(f"unknown method {method!r}; use 'auto', 'lsa' or 'lp'")


def _solve_lsa(U, allowed, mun, dem):
    from scipy.optimize import linear_sum_assignment

    n, m = U.shape
    # Expand the side with capacities > 1 into unit copies; the other side has capacity <= 1,
    # so no UAV-target pair can be chosen twice. Unassigned == utility 0 (U >= 0).
    rows = np.repeat(np.arange(n), np.minimum(mun, m))
    cols = np.repeat(np.arange(m), np.minimum(dem, n))
    x = np.zeros((n, m), dtype=bool)
    if rows.size == 0 or cols.size == 0:
        return x, 0.0, "lsa"
    W = np.where(allowed, U, 0.0)[np.ix_(rows, cols)]
    r, c = linear_sum_assignment(W, maximize=True)
    take = W[r, c] > 0
    x[rows[r[take]], cols[c[take]]] = True
    return x, _pairs_objective(x, U), "lsa"


def _solve_lp(U, allowed, mun, dem, demand_mode):
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n, m = U.shape
    ii, jj = np.nonzero(allowed)
    x = np.zeros((n, m), dtype=bool)
    nv = ii.size
    if demand_mode == "exact" and np.any(dem > allowed.sum(axis=0)):
        j = int(np.nonzero(dem > allowed.sum(axis=0))[0][0])
        raise InfeasibleAllocation(
            f"target {j} demands {dem[j]} UAVs but only {int(allowed[:, j].sum())} may take it"
        )
    if nv == 0:
        if demand_mode == "exact" and np.any(dem > 0):
            raise InfeasibleAllocation("exact demand with no allowed pair")
        return x, 0.0, "lp"
    k = np.arange(nv)
    A_u = coo_matrix((np.ones(nv), (ii, k)), shape=(n, nv))
    A_t = coo_matrix((np.ones(nv), (jj, k)), shape=(m, nv))
    kw = dict(c=-U[ii, jj], bounds=(0.0, 1.0), method="highs-ds")
    if demand_mode == "exact":
        res = linprog(A_ub=A_u.tocsr(), b_ub=mun, A_eq=A_t.tocsr(), b_eq=dem, **kw)
    else:
        from scipy.sparse import vstack

        res = linprog(A_ub=vstack([A_u, A_t]).tocsr(), b_ub=np.concatenate([mun, dem]), **kw)
    if res.status == 2:
        raise InfeasibleAllocation(f"no assignment meets the constraints: {res.message}")
    if res.status != 0:
        raise InfeasibleAllocation(f"LP solver failed: {res.message}")
    v = res.x
    # Totally unimodular constraints: the simplex vertex is integral up to round-off.
    if np.max(np.abs(v - np.round(v))) > 1e-6:
        raise InfeasibleAllocation("LP vertex not integral (unexpected for a transportation problem)")
    sel = np.round(v) > 0.5
    x[ii[sel], jj[sel]] = True
    return x, _pairs_objective(x, U), "lp"


def solve_milp(
    U,
    allowed=None,
    munitions=None,
    demand=None,
    *,
    demand_mode: str = "at_most",
    time_limit_s: float | None = None,
) -> tuple[np.ndarray, float]:
    """Reference: the same 0/1 programme with explicit integrality (``scipy.optimize.milp``).

    Dense formulation over all n*m pairs, disallowed pairs fixed to 0 by bounds.

    Parameters
    ----------
    U : array_like, (n, m)
        Utility of each pair [1].
    allowed : array_like of bool, (n, m), optional
        Pairs that may be chosen (default all).
    munitions : array_like of int, (n,), optional
        Most targets per UAV (default 1).
    demand : array_like of int, (m,), optional
        UAVs per target (default 1).
    demand_mode : {"at_most", "exact"}
        ``sum_i x_ij <= k_j`` or ``= k_j``.
    time_limit_s : float, optional
        Solver time limit [s].

    Returns
    -------
    x : ndarray of bool, (n, m)
        Assignment.
    objective : float
        ``sum U_ij x_ij`` [1].
    """
    from scipy.optimize import Bounds, LinearConstraint, milp

    U, allowed, mun, dem = _check_caps(U, allowed, munitions, demand)
    n, m = U.shape
    c = -np.where(allowed, U, 0.0).ravel()
    A_rows = np.kron(np.eye(n), np.ones((1, m)))  # sum over targets for each UAV
    A_cols = np.kron(np.ones((1, n)), np.eye(m))  # sum over UAVs for each target
    lo_t = dem.astype(float) if demand_mode == "exact" else np.zeros(m)
    cons = [LinearConstraint(A_rows, 0, mun), LinearConstraint(A_cols, lo_t, dem)]
    opts = {} if time_limit_s is None else {"time_limit": time_limit_s}
    res = milp(
        c,
        constraints=cons,
        integrality=np.ones(n * m),
        bounds=Bounds(0, allowed.ravel().astype(float)),
        options=opts,
    )
    if res.x is None:
        raise InfeasibleAllocation(f"MILP found no assignment: {res.message}")
    x = (np.round(res.x) > 0.5).reshape(n, m)
    return x, _pairs_objective(x, U)


def solve_greedy(U, allowed=None, munitions=None, demand=None) -> tuple[np.ndarray, float]:
    """Heuristic for comparison: take pairs by descending utility while capacity remains.

    Parameters
    ----------
    U : array_like, (n, m)
        Utility of each pair [1].
    allowed : array_like of bool, (n, m), optional
        Pairs that may be chosen (default all).
    munitions : array_like of int, (n,), optional
        Most targets per UAV (default 1).
    demand : array_like of int, (m,), optional
        Most UAVs per target (default 1).

    Returns
    -------
    x : ndarray of bool, (n, m)
        Assignment.
    objective : float
        ``sum U_ij x_ij`` [1].
    """
    U, allowed, mun, dem = _check_caps(U, allowed, munitions, demand)
    mun, dem = mun.copy(), dem.copy()
    x = np.zeros(U.shape, dtype=bool)
    ii, jj = np.nonzero(allowed & (U > 0))
    for k in np.argsort(-U[ii, jj], kind="stable"):
        i, j = ii[k], jj[k]
        if mun[i] > 0 and dem[j] > 0:
            x[i, j] = True
            mun[i] -= 1
            dem[j] -= 1
    return x, _pairs_objective(x, U)


def allocate(
    problem: AllocationProblem,
    weights: SatisficingWeights = SatisficingWeights(),
    *,
    demand_mode: str = "at_most",
    method: str = "auto",
) -> Allocation:
    """Satisficing sets per UAV, then the exact global allocation over satisficing pairs.

    Parameters
    ----------
    problem : AllocationProblem
        Pair parameters.
    weights : SatisficingWeights
        Weights and boldness [1].
    demand_mode : {"at_most", "exact"}
        Target demand as an upper bound or an equality.
    method : {"auto", "lsa", "lp", "milp", "greedy"}
        ``"auto"``/``"lsa"``/``"lp"`` are exact, ``"milp"`` the reference, ``"greedy"`` the
        heuristic.

    Returns
    -------
    Allocation
        Assignment, pairs, objective [1], solver used and the satisficing sets.
    """
    sets = satisficing_sets(problem, weights)
    allowed = sets.satisficing
    U = sets.utility
    if method == "milp":
        x, obj = solve_milp(U, allowed, problem.munitions, problem.demand, demand_mode=demand_mode)
        used = "milp"
    elif method == "greedy":
        x, obj = solve_greedy(U, allowed, problem.munitions, problem.demand)
        used = "greedy"
    else:
        x, obj, used = solve_assignment(
            U, allowed, problem.munitions, problem.demand, demand_mode=demand_mode, method=method
        )
    pairs = [(problem.uav_ids[i], problem.target_ids[j]) for i, j in zip(*np.nonzero(x))]
    return Allocation(x, pairs, obj, used, sets)


# --------------------------------------------------------------------------- builders
@dataclass(frozen=True)
class PairEstimate:
    """What the single-UAV manager learns about one UAV-target pair.

    Parameters
    ----------
    path_length_m : float
        Route length [m].
    path_threat : float
        Route exposure (integral of the threat density) [m].
    pk : float
        Kill probability [0..1].
    attack_efficiency : float
        Attack efficiency [0..1].
    attack_threat : float
        Danger during the attack [0..1].
    route : Route or None
        The planner's route (``None`` for a bound or estimate).
    """

    path_length_m: float
    path_threat: float
    pk: float
    attack_efficiency: float = 1.0
    attack_threat: float = 0.0
    route: object = None


def build_problem(
    uavs: Sequence[UAV], targets: Sequence[Target], estimate: Callable[[UAV, Target], PairEstimate | None]
) -> tuple[AllocationProblem, dict]:
    """Assemble an :class:`AllocationProblem` by calling ``estimate`` on every compatible pair.

    ``estimate`` returns None when the pair is impossible (e.g. the planner raised). Range is
    checked here: a pair is feasible only if ``path_length_m <= uav.range_m``.

    Parameters
    ----------
    uavs : sequence of UAV
        The UAVs (positions ENU [m], range [m]).
    targets : sequence of Target
        The targets.
    estimate : callable (UAV, Target) -> PairEstimate or None
        Pair estimator (e.g. :func:`planner_estimator`).

    Returns
    -------
    problem : AllocationProblem
        The assembled problem.
    estimates : dict (i, j) -> PairEstimate
        Estimates of the feasible pairs (with routes when planned).
    """
    if len(uavs) == 0:
        raise InvalidInput("allocation needs at least one UAV")
    if len(targets) == 0:
        raise InvalidInput("allocation needs at least one target (empty target list)")
    n, m = len(uavs), len(targets)
    arrs = {k: np.zeros((n, m)) for k in ("pk", "eff", "len", "thr", "att")}
    feas = np.zeros((n, m), dtype=bool)
    est: dict = {}
    for i, u in enumerate(uavs):
        for j, t in enumerate(targets):
            if u.uav_class not in t.allowed_classes:
                continue
            e = estimate(u, t)
            if e is None or not e.path_length_m <= u.range_m:
                continue
            feas[i, j] = True
            est[(i, j)] = e
            arrs["pk"][i, j], arrs["eff"][i, j] = e.pk, e.attack_efficiency
            arrs["len"][i, j], arrs["thr"][i, j], arrs["att"][i, j] = (
                e.path_length_m,
                e.path_threat,
                e.attack_threat,
            )
    prob = AllocationProblem(
        tuple(u.id for u in uavs),
        tuple(t.id for t in targets),
        arrs["pk"],
        np.array([t.value for t in targets], dtype=float),
        arrs["eff"],
        arrs["len"],
        arrs["thr"],
        arrs["att"],
        feas,
        np.array([u.munitions for u in uavs]),
        np.array([t.demand for t in targets]),
    )
    return prob, est


class PlannerEstimator:
    """Pair estimates from the route planner: exact routes on demand, lower bounds in bulk.

    Calling it, ``est(u, t)``, plans the pair's route with
    :func:`decision.planning.plan_route` (the exact cost the mission would fly; ``None`` when
    planning fails). :meth:`lower_bounds` costs every pair at once from one backward search
    per target: the whole-map coarse grid of :mod:`decision.costmap` in its ``"lower"`` mode,
    i.e. a relaxed problem with the turn, leg, climb and range limits dropped, the threat
    density on an edge taken as the smaller of its two end nodes', no-fly nodes removed, the
    grid cost divided by the 8-connected stretch ``1.0824`` and floored at the straight-line
    cost. It is a lower bound of the planned cost for level pairs (start and target at the
    grid's altitude) up to the density sampling of a grid of ``leg_m / 2``; the tests check it
    against full planning pair by pair. :func:`allocate_planned` plans exactly only the pairs
    the allocator chooses.

    Parameters
    ----------
    field : ThreatField
        Threats (ENU [m]).
    limits : PlatformLimits
        Platform limits of every UAV (its ``max_route_m`` is the UAV's range cap).
    config : PlannerConfig
        Planner settings (``rcs_m2`` is replaced by each UAV's).
    pk : callable (UAV, Target) -> float
        Kill (or jamming) probability of a pair [0..1].
    attack_efficiency, attack_threat : callable (UAV, Target) -> float, optional
        Pair attack efficiency and threat [0..1]; default 1 and 0.
    jam_factors : mapping of radar id -> float, optional
        Detection-range factors (jamming) [1].
    """

    def __init__(
        self,
        field: ThreatField,
        limits,
        config,
        pk: Callable[[UAV, Target], float],
        attack_efficiency: Callable[[UAV, Target], float] | None = None,
        attack_threat: Callable[[UAV, Target], float] | None = None,
        jam_factors=None,
    ):
        from .planning import PlanCache

        self.field, self.limits, self.config = field, limits, config
        self.pk, self.attack_efficiency, self.attack_threat = pk, attack_efficiency, attack_threat
        self.jam_factors = jam_factors
        self.cache = PlanCache()
        self.map_xy: tuple[float, float, float, float] | None = None
        self.planned = 0
        self.estimate_mode = "hard"

    def prepare(self, uavs: Sequence[UAV], targets: Sequence[Target]) -> None:
        """Fix the map to one that holds every UAV and target (so pairs share grids).

        Parameters
        ----------
        uavs, targets : sequences of UAV and Target
            The allocation's UAVs and targets (positions ENU [m]).
        """
        from .planning import planning_bounds

        pts = [u.pos_enu_m for u in uavs] + [t.pos_enu_m for t in targets]
        self.map_xy = planning_bounds(self.field, pts, self.config)

    def _pair(self, u: UAV, t: Target, length: float, threat: float, route) -> PairEstimate:
        return PairEstimate(
            float(length),
            float(threat),
            float(self.pk(u, t)),
            1.0 if self.attack_efficiency is None else float(self.attack_efficiency(u, t)),
            0.0 if self.attack_threat is None else float(self.attack_threat(u, t)),
            route,
        )

    def __call__(self, u: UAV, t: Target) -> PairEstimate | None:
        """Exact estimate of one pair: its planned route (``None`` if planning fails).

        Parameters
        ----------
        u : UAV
            The UAV (position ENU [m], heading [rad], RCS [m^2]).
        t : Target
            The target (aim point ENU [m]).

        Returns
        -------
        PairEstimate or None
            Route length [m] and exposure [m] of the planned route.
        """

        from .planning import plan_route

        cfg = replace(self.config, rcs_m2=u.rcs_m2, map_xy=self.map_xy)
        self.planned += 1
        try:
            r = plan_route(
                self.field,
                u.pos_enu_m,
                u.heading_rad,
                t.pos_enu_m,
                self.limits,
                cfg,
                jam_factors=self.jam_factors,
                cache=self.cache,
            )
        except PlanningError:
            return None
        return self._pair(u, t, r.length_m, r.exposure, r)

    def plan_many(self, pairs: Sequence[tuple[UAV, Target]]) -> list[PairEstimate | None]:
        """Exact estimates of several pairs, as ``[self(u, t) for u, t in pairs]``.

        The routes are planned together: their smoothing and refinement run in lockstep and
        share the threat-integration calls (:func:`decision.planning._plan_routes`), which
        gives the same routes with less per-call overhead.

        Parameters
        ----------
        pairs : sequence of (UAV, Target)
            The pairs (positions ENU [m], headings [rad]).

        Returns
        -------
        list of PairEstimate or None
            Each pair's estimate from its planned route (``None`` if planning fails).
        """
        from .planning import _plan_routes

        calls = []
        for u, t in pairs:
            cfg = replace(self.config, rcs_m2=u.rcs_m2, map_xy=self.map_xy)
            args = (self.field, u.pos_enu_m, u.heading_rad, t.pos_enu_m, self.limits, cfg)
            calls.append((args, {"jam_factors": self.jam_factors, "cache": self.cache}))
        self.planned += len(calls)
        out: list[PairEstimate | None] = []
        for (u, t), r in zip(pairs, _plan_routes(calls)):
            out.append(None if isinstance(r, PlanningError) else self._pair(u, t, r.length_m, r.exposure, r))
        return out

    def lower_bounds(
        self, uavs: Sequence[UAV], targets: Sequence[Target]
    ) -> tuple[np.ndarray, dict[tuple[int, int], PairEstimate]]:
        """Relaxed (lower-bound) estimates of every pair, one backward search per target.

        Why the cost is a lower bound of the planned cost ``C = w_len L + w_threat X`` of a
        level pair (start and target at the grid's altitude):

        1. *Relaxation.* The planner's route obeys the turn, minimum-leg, climb and range
           limits; the bound drops them, so it bounds the cheapest route of any shape.
        2. *Density.* A grid edge is costed with the smaller of its end nodes' densities,
           each the minimum over the node's 3 x 3 neighbourhood, i.e. over every grid cell
           touching the node. Radar cover (``1 - d^2 / R^2``, floored at 0) is concave in
           position, so its minimum over a cell is at a cell corner: a route crossing the
           cell never sees less. Weapon envelopes (an annulus and an altitude cap) and weather
           zones are indicator-shaped, not concave: there the bound holds only up to the
           grid's sampling (spacing ``leg_m / 2``).
        3. *Length.* An 8-connected grid path is at most ``1 / cos(22.5 deg) = 1.0824`` times
           the straight line it follows, so the grid cost is divided by that stretch; the
           piece from the start to its node is credited at ``w_len`` per metre, and the
           result is never below ``w_len`` times the straight-line distance (which every
           route pays).
        4. *No-fly zones.* A node counts as blocked only when its whole 3 x 3 neighbourhood
           is, so the relaxed graph never closes a gap a route could use.

        The tests check ``lower bound <= planned cost`` pair by pair against
        :func:`decision.planning.plan_route` on fields with radars, weapon sites and no-fly
        walls (tests/test_planning_complete.py, tests/test_allocation_scale.py).

        Parameters
        ----------
        uavs, targets : sequences of UAV and Target
            Positions ENU [m].

        Returns
        -------
        cost : ndarray, shape (N, M)
            Lower bound of ``w_len * length + w_threat * exposure`` [1] (``inf``: no grid path).
        estimates : dict (i, j) -> PairEstimate
            Length [m] and exposure [m] of the relaxed path (no route).
        """
        from .costmap import CostGrid, grid_key

        if self.map_xy is None:
            self.prepare(uavs, targets)
        cfg = self.config
        bounds = self.map_xy
        assert bounds is not None
        n, m = len(uavs), len(targets)
        cost = np.full((n, m), np.inf)
        out: dict[tuple[int, int], PairEstimate] = {}
        groups: dict[tuple[float, float], tuple[list[int], list[int]]] = {}
        for i, u in enumerate(uavs):
            for j, t in enumerate(targets):
                key = (float(u.rcs_m2), float(t.pos_enu_m[2]))
                gi, gj = groups.setdefault(key, ([], []))
                if not gi or gi[-1] != i:
                    gi.append(i)
                if j not in gj:
                    gj.append(j)
        spacing = cfg.heuristic_grid_m or cfg.leg_m / 2.0
        for (rcs, z), (ii, jj) in groups.items():
            # the same grid the exact routes of level pairs are planned on (shared via the cache)
            key = grid_key(bounds, spacing, z, rcs, self.jam_factors, cfg.w_len, cfg.w_threat)
            grid = self.cache.grid(
                self.field,
                key,
                lambda rcs=rcs, z=z: CostGrid.build(
                    self.field,
                    bounds,
                    spacing,
                    z,
                    self.field.radar_ranges(rcs, self.jam_factors),
                    cfg.w_len,
                    cfg.w_threat,
                    cfg.max_grid_nodes,
                ),
            )
            G = [targets[j].pos_enu_m for j in jj]
            S = [uavs[i].pos_enu_m for i in ii]
            c = grid.lower_bounds(G, S, "lower")[0]
            # the allocator's estimate: the same search on the plain grid (mean densities),
            # whose length / exposure split follows the planned route's much more closely
            ce, L, X = grid.lower_bounds(G, S, self.estimate_mode)
            for a, i in enumerate(ii):
                for b, j in enumerate(jj):
                    cost[i, j] = c[a, b]
                    if np.isfinite(ce[a, b]):
                        out[(i, j)] = self._pair(uavs[i], targets[j], L[a, b], X[a, b], None)
                    else:  # no coarse-grid path: keep the straight line, exact planning decides
                        d = float(np.linalg.norm(np.subtract(uavs[i].pos_enu_m, targets[j].pos_enu_m)))
                        out[(i, j)] = self._pair(uavs[i], targets[j], d, 0.0, None)
        return cost, out


def planner_estimator(
    field: ThreatField,
    limits,
    config,
    pk: Callable[[UAV, Target], float],
    attack_efficiency: Callable[[UAV, Target], float] | None = None,
    attack_threat: Callable[[UAV, Target], float] | None = None,
    jam_factors=None,
) -> PlannerEstimator:
    """An ``estimate`` callable for :func:`build_problem` that plans each pair's route.

    Parameters
    ----------
    field : ThreatField
        Threats (ENU [m]).
    limits : PlatformLimits
        Platform limits.
    config : PlannerConfig
        Planner settings (``rcs_m2`` replaced by each UAV's).
    pk : callable (UAV, Target) -> float
        Kill probability [0..1].
    attack_efficiency, attack_threat : callable, optional
        Pair attack efficiency and threat [0..1].
    jam_factors : mapping, optional
        Radar id -> detection-range factor [1].

    Returns
    -------
    PlannerEstimator
        ``est(u, t)`` plans the route (path length [m] and exposure [m]; ``None`` when
        planning fails: goal in a no-fly zone, unreachable); :func:`allocate_planned` uses its
        lower bounds to plan only the chosen pairs.
    """
    return PlannerEstimator(field, limits, config, pk, attack_efficiency, attack_threat, jam_factors)


def allocate_planned(
    uavs: Sequence[UAV],
    targets: Sequence[Target],
    estimate: Callable[[UAV, Target], PairEstimate | None],
    weights: SatisficingWeights = SatisficingWeights(),
    *,
    demand_mode: str = "at_most",
    method: str = "auto",
    max_rounds: int = 50,
    exact_rows: bool = False,
    compete: float = 0.25,
) -> tuple[AllocationProblem, Allocation, dict]:
    """Allocation costed by the planner, planning exact routes only for the chosen pairs.

    With a :class:`PlannerEstimator`: every pair starts at its lower bound
    (:meth:`PlannerEstimator.lower_bounds`); the allocation is solved, the chosen pairs not
    yet planned are planned exactly (a pair whose route fails or exceeds the UAV's range
    becomes infeasible), and the allocation is solved again, until every chosen pair is
    exact. The returned problem holds exact values for the chosen pairs (and every pair
    planned on the way) and lower bounds elsewhere. Any other ``estimate`` callable is
    evaluated on every pair (:func:`build_problem`).

    What is guaranteed: every chosen pair's length and exposure are those of its planned
    route (:func:`decision.planning.plan_route` on the estimator's map). What is not: equality
    with the allocation over fully planned costs. A pair's utility ``S - b R`` depends on its
    whole row (the rejectability is scaled by the row's largest length and exposure and
    normalised by the row's sum), so it is not monotone in the pair's own cost and a cost
    lower bound gives no utility bound; the route exposures are small and steer ``R`` through
    the row maximum, and the grid's exposure estimates are far from the planned ones. Measured
    (bench/bench_decision.py, random 8 x 7 and 32 x 7 instances): the lazy answer scores
    8-22 % below the full-planning optimum; ``exact_rows=True`` (chosen UAVs' rows exact, and
    their rivals') equals it but then plans nearly every pair. The mission therefore plans
    every pair up to ``uavsim.mission.allocator.EXACT_PAIRS_MAX`` pairs.

    Parameters
    ----------
    uavs, targets : sequences of UAV and Target
        The allocation's UAVs and targets.
    estimate : callable (UAV, Target) -> PairEstimate or None
        Usually :func:`planner_estimator`'s result.
    weights : SatisficingWeights
        Satisficing weights and boldness.
    demand_mode, method : str
        As in :func:`allocate`.
    exact_rows : bool
        Plan every pair of a chosen UAV exactly, not only the chosen pair: the satisficing
        sets normalise over a UAV's whole row, so this reproduces the full-planning
        allocation far more often, at ``(chosen UAVs) x (targets)`` plans. The rows of
        unchosen UAVs whose estimated utility for a chosen target is within ``compete``
        (relative) of the chosen pair's are planned as well.
    compete : float
        Relative utility margin of a rival UAV (``exact_rows`` only) [1].
    max_rounds : int
        Rounds before every remaining pair is planned exactly (a safeguard; convergence takes
        a few rounds).

    Returns
    -------
    problem : AllocationProblem
        The final problem (chosen pairs exact).
    allocation : Allocation
        ``allocate(problem, weights)``.
    estimates : dict (i, j) -> PairEstimate
        The estimate of every feasible pair (``route`` set where planned exactly).
    """
    if not isinstance(estimate, PlannerEstimator):
        prob, est = build_problem(uavs, targets, estimate)
        return prob, allocate(prob, weights, demand_mode=demand_mode, method=method), est
    if len(uavs) == 0 or len(targets) == 0:
        prob, est = build_problem(uavs, targets, estimate)  # raises the usual InvalidInput
    estimate.prepare(uavs, targets)
    _, lb = estimate.lower_bounds(uavs, targets)
    exact: dict[tuple[int, int], PairEstimate | None] = {}
    index_u = {id(u): i for i, u in enumerate(uavs)}
    index_t = {id(t): j for j, t in enumerate(targets)}

    def table(u: UAV, t: Target) -> PairEstimate | None:
        k = (index_u[id(u)], index_t[id(t)])
        return exact[k] if k in exact else lb.get(k)

    for rnd in range(max_rounds + 1):
        prob, est = build_problem(uavs, targets, table)
        res = allocate(prob, weights, demand_mode=demand_mode, method=method)
        chosen = [(int(i), int(j)) for i, j in zip(*np.nonzero(res.x))]
        if exact_rows:  # a chosen UAV's whole row feeds its satisficing normalisation
            rows_set = {i for i, _ in chosen}
            # and an unchosen UAV whose estimated utility for a chosen target comes within
            # ``compete`` of the chosen pair's may win it once planned: plan its row too
            assert res.sets is not None
            U = res.sets.utility
            for i, j in list(chosen):
                rival = np.nonzero(
                    res.sets.satisficing[:, j] & (U[:, j] >= U[i, j] - compete * abs(U[i, j]))
                )[0]
                rows_set.update(int(k) for k in rival)
            rows = sorted(rows_set)
            chosen = [
                (i, j)
                for i in rows
                for j in range(len(targets))
                if (i, j) in lb and uavs[i].uav_class in targets[j].allowed_classes
            ]
        todo = [k for k in chosen if k not in exact]
        if not todo:
            return prob, res, est
        if rnd == max_rounds:  # safeguard: plan everything left
            todo = [
                (i, j)
                for i, j in lb
                if (i, j) not in exact and uavs[i].uav_class in targets[j].allowed_classes
            ]
        # planned together (same routes as one by one, shared integration calls)
        for k, e in zip(todo, estimate.plan_many([(uavs[i], targets[j]) for i, j in todo])):
            exact[k] = e
    raise AssertionError("unreachable")  # pragma: no cover


def radar_targets(
    field: ThreatField,
    *,
    altitude_m: float | None = None,
    value: float = 1.0,
    demand: int = 1,
    jammer_classes: tuple[str, ...] = ("A",),
) -> list[Target]:
    """Radars of ``field`` as targets that only jammers (class A) may take.

    Parameters
    ----------
    field : ThreatField
        Threats; each radar becomes one target.
    altitude_m : float, optional
        Replaces the aim point's height (jammers stand off at flight altitude) [m].
    value : float
        Value per unit radar weight [1]; a radar's value is ``value * radar.weight``.
    demand : int
        Jammers per radar.
    jammer_classes : tuple of str
        UAV classes that may jam.

    Returns
    -------
    list of Target
        One target per radar, id = radar id.
    """
    ids = field.radar_ids
    out = []
    for rid, r in zip(ids, field.radars):
        p = np.asarray(r.pos_enu_m, dtype=float).copy()
        if altitude_m is not None:
            p[2] = altitude_m
        out.append(Target(rid, tuple(p), "radar", value * r.weight, demand, jammer_classes))
    return out
