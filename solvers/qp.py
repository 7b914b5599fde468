"""Convex quadratic programs solved by OSQP directly, with Clarabel as the fallback.

The declaration stays the CasADi one. Once per declaration it is canonicalised to OSQP's form

    min 1/2 x^T P x + q^T x + c0   s.t.  l <= A x <= u

with the structural sparsity of ``P`` (upper triangle) and ``A`` fixed, and one CasADi
Function of the parameters giving the nonzeros of ``P`` and ``A`` and the vectors ``q``, ``l``,
``u`` (variable bounds are extra rows of ``A``). MX declarations are expanded to SX once for
this. One ``osqp.OSQP`` is set up at the first solve; a re-solve after ``Problem.set``
evaluates that Function into preallocated buffers and ``update()``s only what changed (a
matrix only when its values did, which costs a refactorisation), warm-started from the last
solution. The tolerances asked for are the ones OSQP runs at, and those Clarabel runs at when
OSQP fails (they are reported in ``Result.stats['attempts']``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from scipy import sparse

from wellposed.errors import DeclarationError, SolverMismatchError, UnknownNameError
from wellposed.solvers.base import Backend, Outcome, register_solver
from wellposed.solvers.result import Status

CONVEXITY_TOL = 1e-9
BACKENDS = ("osqp", "clarabel")
OSQP_INFINITY = 1e30

# OSQP's status text (osqp 1.x ``info.status``) onto ours; Clarabel's after it.
OSQP_CODES = {
    "solved": "optimal",
    "solved inaccurate": "inaccurate",
    "primal infeasible": "infeasible",
    "primal infeasible inaccurate": "infeasible_inaccurate",
    "dual infeasible": "unbounded",
    "dual infeasible inaccurate": "unbounded_inaccurate",
    "maximum iterations reached": "iteration_limit",
    "run time limit reached": "iteration_limit",
    "problem non convex": "non_convex",
}
CLARABEL_CODES = {
    "Solved": "optimal",
    "AlmostSolved": "inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "iteration_limit",
    "MaxTime": "iteration_limit",
}
FINAL_CODES = ("optimal", "infeasible", "unbounded")  # no fallback after these


@dataclass
class CanonicalQP:
    """``P`` (upper triangle), ``q``, ``c0``, ``A``, ``l``, ``u`` of a declaration.

    ``data`` maps the parameter vector to one column ``[Px; q; c0; Ax; g0]`` (nonzeros of ``P``
    and ``A`` in CSC order, ``g0`` the constraint values at ``x = 0``); ``rows_bounds`` are the
    variables with a finite bound, which become identity rows of ``A`` after the constraints.
    """

    n: int
    m: int
    P_pattern: ca.Sparsity
    A_pattern: ca.Sparsity
    data: ca.Function
    sizes: tuple[int, int, int, int, int]
    P_depends: bool
    A_depends: bool
    q_depends: bool
    bounds_depend: bool  # l and u move with the parameters only through g0
    lbg: np.ndarray
    ubg: np.ndarray
    bound_rows: np.ndarray
    bound_lower: np.ndarray
    bound_upper: np.ndarray

    @classmethod
    def build(cls, compiled) -> CanonicalQP:
        problem = compiled.problem
        X, P = compiled.X, compiled.P
        f = problem.objective.expr
        g = ca.vertcat(*[c.expr for c in compiled.constraints]) if compiled.constraints else None
        if isinstance(X, ca.MX):  # canonicalise on SX: one expansion, scalar derivatives
            outputs = [f] if g is None else [f, g]
            expanded = ca.Function("qp_expand", [X, P], outputs).expand()
            X, P = ca.SX.sym("x", X.shape[0]), ca.SX.sym("p", P.shape[0])
            results = expanded(X, P)
            results = results if isinstance(results, tuple | list) else [results]
            f, g = results[0], (results[1] if g is not None else None)
        g = ca.SX(0, 1) if g is None else g
        if not ca.is_quadratic(f, X):
            raise SolverMismatchError(
                f"solver 'qp' needs a quadratic objective; that of '{problem.name}' is not"
            )
        if g.numel() and not ca.is_linear(g, X):
            for c in compiled.constraints:
                name = c.name
                if not ca.is_linear(g[compiled.constraint_slices[name]], X):
                    raise SolverMismatchError(
                        f"solver 'qp' needs linear constraints; constraint '{name}' is nonlinear"
                    )
        zero = ca.DM.zeros(compiled.nx)
        hessian = ca.triu(ca.hessian(f, X)[0])
        gradient = ca.substitute(ca.gradient(f, X), X, zero)
        constant = ca.substitute(f, X, zero)
        jacobian = ca.jacobian(g, X)
        offset = ca.substitute(g, X, zero)
        pieces = [
            ca.vertcat(*hessian.nonzeros()) if hessian.nnz() else ca.SX(0, 1),
            gradient,
            constant,
            ca.vertcat(*jacobian.nonzeros()) if jacobian.nnz() else ca.SX(0, 1),
            offset,
        ]
        data = ca.Function("qp_data", [P], [ca.vertcat(*pieces)])
        has_parameters = P.numel() > 0

        def depends(piece: ca.SX) -> bool:
            return has_parameters and piece.numel() > 0 and bool(ca.depends_on(piece, P))

        finite = np.isfinite(compiled.lower) | np.isfinite(compiled.upper)
        rows = np.flatnonzero(finite)
        return cls(
            n=compiled.nx,
            m=g.numel() + rows.size,
            P_pattern=hessian.sparsity(),
            A_pattern=jacobian.sparsity(),
            data=data,
            sizes=tuple(int(piece.numel()) for piece in pieces),
            P_depends=depends(pieces[0]),
            A_depends=depends(pieces[3]),
            q_depends=depends(pieces[1]),
            bounds_depend=depends(pieces[4]),
            lbg=compiled.lbg,
            ubg=compiled.ubg,
            bound_rows=rows,
            bound_lower=compiled.lower[rows],
            bound_upper=compiled.upper[rows],
        )


class Evaluated:
    """The canonical data at one parameter vector, sliced out of one preallocated buffer."""

    def __init__(self, canonical: CanonicalQP):
        self.canonical = canonical
        self.buffer = np.zeros(sum(canonical.sizes))
        bounds = np.cumsum((0, *canonical.sizes))
        self.Px, self.q, c0, self.Ax, self.g0 = (
            self.buffer[bounds[i] : bounds[i + 1]] for i in range(5)
        )
        self._c0 = c0
        self._call, self._evaluate = canonical.data.buffer()
        self._call.set_res(0, memoryview(self.buffer))
        self._p = np.zeros(max(canonical.data.size1_in(0), 0))
        self._call.set_arg(0, memoryview(self._p))
        ng = canonical.lbg.size
        self.lower = np.concatenate([np.zeros(ng), canonical.bound_lower])
        self.upper = np.concatenate([np.zeros(ng), canonical.bound_upper])

    def at(self, p: np.ndarray) -> None:
        if self._p.size:
            self._p[:] = p
        self._evaluate()
        ng = self.canonical.lbg.size
        if ng:  # an infinite side minus a finite offset stays infinite (no warning)
            np.subtract(self.canonical.lbg, self.g0, out=self.lower[:ng])
            np.subtract(self.canonical.ubg, self.g0, out=self.upper[:ng])

    @property
    def c0(self) -> float:
        return float(self._c0[0])

    def P_matrix(self) -> sparse.csc_matrix:
        pattern = self.canonical.P_pattern
        n = self.canonical.n
        return sparse.csc_matrix(
            (self.Px.copy(), np.array(pattern.row()), np.array(pattern.colind())), shape=(n, n)
        )

    def A_matrix(self) -> sparse.csc_matrix:
        canonical = self.canonical
        pattern, n = canonical.A_pattern, canonical.n
        ng = canonical.lbg.size
        constraints = sparse.csc_matrix(
            (self.Ax.copy(), np.array(pattern.row()), np.array(pattern.colind())), shape=(ng, n)
        )
        rows = canonical.bound_rows
        identity = sparse.csc_matrix(
            (np.ones(rows.size), (np.arange(rows.size), rows)), shape=(rows.size, n)
        )
        return sparse.vstack([constraints, identity], format="csc")


class OsqpWorkspace:
    """One ``osqp.OSQP`` for one declaration and one set of settings, updated in place."""

    def __init__(self, evaluated: Evaluated, settings: dict[str, Any]):
        import osqp

        self.evaluated = evaluated
        self.settings = settings
        A = evaluated.A_matrix()
        canonical = evaluated.canonical
        # where the constraint rows' nonzeros sit in the stacked A's CSC data
        self._A_order = _stacked_positions(canonical)
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=evaluated.P_matrix(),
            q=evaluated.q.copy(),
            A=A,
            l=_clip_infinite(evaluated.lower),
            u=_clip_infinite(evaluated.upper),
            **settings,
        )
        self.last = {
            "q": evaluated.q.copy(),
            "l": evaluated.lower.copy(),
            "u": evaluated.upper.copy(),
            "Px": evaluated.Px.copy(),
            "Ax": evaluated.Ax.copy(),
        }
        self.Ax = A.data.copy()
        self.solved = False
        inner = getattr(self.solver, "_solver", None)  # the compiled solver, where it is there
        usable = all(hasattr(inner, a) for a in ("update_data_vec", "update_data_mat", "solution"))
        self._inner = inner if usable else None

    def solve(self) -> tuple[str, int, np.ndarray]:
        """OSQP's status text, iterations and a copy of the primal solution.

        Calls the compiled solver the ``osqp.OSQP`` wrapper holds: its ``solve()`` rebuilds a
        namespace of every info field on each call, which costs more than a warm re-solve of a
        small QP. Falls back to the public call if that attribute is not there.
        """
        inner = self._inner
        if inner is None:
            answer = self.solver.solve(raise_error=False)
            return str(answer.info.status), int(answer.info.iter), np.array(answer.x)
        inner.solve()
        info = inner.info
        return str(info.status), int(info.iter), np.array(inner.solution.x)

    def update(self) -> list[str]:
        """``update()`` OSQP with what changed since the last solve; the names changed."""
        evaluated, last, changes = self.evaluated, self.last, {}
        canonical = evaluated.canonical
        if canonical.q_depends and _differs(evaluated.q, last["q"]):
            last["q"][:] = evaluated.q
            changes["q"] = evaluated.q  # OSQP copies what it is given
        if canonical.bounds_depend:
            for name, now in (("l", evaluated.lower), ("u", evaluated.upper)):
                if _differs(now, last[name]):
                    last[name][:] = now
                    changes[name] = _clip_infinite(now)
        if canonical.P_depends and _differs(evaluated.Px, last["Px"]):
            last["Px"][:] = evaluated.Px
            changes["Px"] = evaluated.Px
        if canonical.A_depends and _differs(evaluated.Ax, last["Ax"]):
            last["Ax"][:] = evaluated.Ax
            self.Ax[self._A_order] = evaluated.Ax
            changes["Ax"] = self.Ax.copy()
        if not changes:
            return []
        inner = self._inner
        if inner is not None:
            # the compiled solver's own calls: osqp.OSQP.update looks its constants up and
            # copies into a derivative cache on every call (vectors are clipped already)
            get = changes.get
            if "q" in changes or "l" in changes or "u" in changes:
                inner.update_data_vec(q=get("q"), l=get("l"), u=get("u"))
            if "Px" in changes or "Ax" in changes:
                inner.update_data_mat(P_x=get("Px"), P_i=None, A_x=get("Ax"), A_i=None)
        else:
            self.solver.update(**changes)
        return sorted(changes)


def _stacked_positions(canonical: CanonicalQP) -> np.ndarray:
    """Positions of the constraint Jacobian's nonzeros in the stacked ``A``'s CSC data."""
    pattern = canonical.A_pattern
    ng, n = canonical.lbg.size, canonical.n
    marks = sparse.csc_matrix(
        (np.arange(1, pattern.nnz() + 1, dtype=float), pattern.row(), pattern.colind()),
        shape=(ng, n),
    )
    rows = canonical.bound_rows
    identity = sparse.csc_matrix(
        (-np.ones(rows.size), (np.arange(rows.size), rows)), shape=(rows.size, n)
    )
    stacked = sparse.vstack([marks, identity], format="csc")
    positions = np.empty(pattern.nnz(), dtype=int)
    labels = stacked.data.astype(int)
    where = np.flatnonzero(labels > 0)
    positions[labels[where] - 1] = where
    return positions


def _differs(now: np.ndarray, before: np.ndarray) -> bool:
    return now.tobytes() != before.tobytes()  # bitwise: cheaper than array_equal on small data


def _clip_infinite(values: np.ndarray) -> np.ndarray:
    return np.clip(values, -OSQP_INFINITY, OSQP_INFINITY)


def _check_convex(evaluated: Evaluated, name: str) -> None:
    n = evaluated.canonical.n
    if n > 3000 or not evaluated.Px.size:
        return  # too large to check densely; OSQP reports "problem non convex" itself
    upper = evaluated.P_matrix().toarray()
    hessian = upper + np.triu(upper, 1).T
    eigenvalues = np.linalg.eigvalsh(hessian)
    if eigenvalues.min() < -CONVEXITY_TOL * max(1.0, abs(eigenvalues.max())):
        raise SolverMismatchError(
            f"solver 'qp' needs a convex objective; the Hessian of '{name}' "
            f"has eigenvalue {eigenvalues.min():.3g}"
        )


def _solve_clarabel(evaluated: Evaluated, options: dict[str, Any]) -> tuple[np.ndarray, str, int]:
    """The same canonical QP through Clarabel at the asked tolerances (its own iteration limit:
    an interior-point method needs tens of iterations where OSQP needs thousands)."""
    import clarabel

    P, A = evaluated.P_matrix(), evaluated.A_matrix()
    lower, upper = evaluated.lower, evaluated.upper
    equal = lower == upper
    has_upper = ~equal & np.isfinite(upper)
    has_lower = ~equal & np.isfinite(lower)
    # Clarabel: A_c x + s = b with s in cones; rows: equalities, then <= u, then >= l
    A_c = sparse.vstack([A[equal], A[has_upper], -A[has_lower]], format="csc")
    b = np.concatenate([upper[equal], upper[has_upper], -lower[has_lower]])
    cones = []
    if equal.any():
        cones.append(clarabel.ZeroConeT(int(equal.sum())))
    if has_upper.any() or has_lower.any():
        cones.append(clarabel.NonnegativeConeT(int(has_upper.sum() + has_lower.sum())))
    settings = clarabel.DefaultSettings()
    settings.verbose = bool(options["verbose"])
    settings.tol_gap_abs = settings.tol_feas = float(options["eps_abs"])
    settings.tol_gap_rel = float(options["eps_rel"])
    solver = clarabel.DefaultSolver(P, evaluated.q.copy(), A_c, b, cones, settings)
    solution = solver.solve()
    code = CLARABEL_CODES.get(str(solution.status), "solver_error")
    return np.asarray(solution.x, dtype=float), code, int(solution.iterations)


OSQP_OPTIONS = (
    "eps_abs", "eps_rel", "max_iter", "polishing", "warm_start", "check_termination", "verbose"
)  # fmt: skip


def _osqp_settings(options: dict[str, Any]) -> dict[str, Any]:
    return {
        "eps_abs": float(options["eps_abs"]),
        "eps_rel": float(options["eps_rel"]),
        "max_iter": int(options["max_iter"]),
        "polishing": bool(options["polishing"]),
        "warm_starting": bool(options["warm_start"]),
        "check_termination": int(options["check_termination"]),
        "verbose": bool(options["verbose"]),
    }


@register_solver
class QuadraticProgram(Backend):
    name = "qp"
    needs_derivatives = True
    OPTIONS: ClassVar[dict[str, Any]] = {
        "backend": "osqp",  # 'osqp' or 'clarabel'; the fallback runs when it fails
        "fallback": "clarabel",  # 'clarabel' or None
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "max_iter": 100_000,
        "polishing": False,
        "warm_start": True,
        "check_termination": 5,
        "verbose": False,
    }
    STATUS_MAP: ClassVar[dict[str, Status]] = {
        "optimal": Status.OPTIMAL,
        "inaccurate": Status.FEASIBLE,
        "infeasible": Status.INFEASIBLE,
        "infeasible_inaccurate": Status.INFEASIBLE,
        "unbounded": Status.UNBOUNDED,
        "unbounded_inaccurate": Status.UNBOUNDED,
        "iteration_limit": Status.ITERATION_LIMIT,
        "non_convex": Status.ERROR,
        "solver_error": Status.ERROR,
    }

    _resolved: ClassVar[dict[tuple, dict[str, Any]]] = {}

    def resolve_options(self, options):
        try:
            key = tuple(sorted(options.items()))
            return dict(self._resolved[key])
        except (KeyError, TypeError):  # not seen yet, or unhashable values
            pass
        resolved = self._validate(options)
        try:
            self._resolved[key] = dict(resolved)
        except TypeError:
            pass
        return resolved

    def _validate(self, options):
        resolved = super().resolve_options(options)
        for key in ("backend", "fallback"):
            value = resolved[key]
            allowed = BACKENDS if key == "backend" else ("clarabel", None)
            if isinstance(value, str):
                value = value.lower()
            if value not in allowed:
                raise UnknownNameError(
                    f"solver 'qp': {key}={resolved[key]!r} is not one of "
                    f"{', '.join(repr(a) for a in allowed)}"
                )
            resolved[key] = value
        for key in ("eps_abs", "eps_rel"):
            value = resolved[key]
            if not isinstance(value, int | float) or not (math.isfinite(value) and value >= 0):
                raise DeclarationError(f"solver 'qp': {key} must be a finite number >= 0")
        for key, smallest in (("max_iter", 1), ("check_termination", 0)):
            if not isinstance(resolved[key], int) or resolved[key] < smallest:
                raise DeclarationError(f"solver 'qp': {key} must be an integer >= {smallest}")
        return resolved

    def check(self, problem, compiled, options) -> None:
        super().check(problem, compiled, options)
        if ("qp", "canonical") in compiled.cache:
            return
        if compiled.nz:
            implicit = [s.name for s in compiled.solves] + [e.name for e in compiled.envelopes]
            raise SolverMismatchError(
                f"solver 'qp' cannot take the implicit quantities of problem '{problem.name}' "
                f"({', '.join(implicit)})"
            )
        canonical = CanonicalQP.build(compiled)
        evaluated = Evaluated(canonical)
        evaluated.at(compiled.parameter_vector())
        _check_convex(evaluated, problem.name)
        compiled.cache[("qp", "canonical")] = evaluated

    def run(self, problem, compiled, x0, seed, options, init) -> Outcome:
        evaluated: Evaluated = compiled.cache[("qp", "canonical")]
        evaluated.at(compiled.parameter_vector())
        attempts: list[dict[str, Any]] = []
        x, code, iterations, changed = x0, "solver_error", 0, []
        for route in (options["backend"], options["fallback"]):
            if route is None or (attempts and route == attempts[-1]["route"]):
                continue
            if route == "osqp":
                # one workspace per settings (keyed on the options they are made from)
                key = ("qp", "osqp", *map(options.__getitem__, OSQP_OPTIONS))
                workspace = compiled.cache.get(key)
                if workspace is None:
                    workspace = OsqpWorkspace(evaluated, _osqp_settings(options))
                    compiled.cache[key] = workspace
                    changed = ["setup"]
                    workspace.solver.warm_start(x=x0)
                else:
                    changed = workspace.update()
                if init is not None:
                    workspace.solver.warm_start(x=x0)
                status, iterations, solution = workspace.solve()
                settings = dict(workspace.settings)
                code = OSQP_CODES.get(status, "solver_error")
                if code in ("optimal", "inaccurate"):
                    x = solution
            else:
                settings = {
                    "tol_gap_abs": options["eps_abs"],
                    "tol_feas": options["eps_abs"],
                    "tol_gap_rel": options["eps_rel"],
                }
                solution, code, iterations = _solve_clarabel(evaluated, options)
                if code in ("optimal", "inaccurate"):
                    x = solution
            attempts.append(
                {"route": route, "code": code, "iterations": iterations, "settings": settings}
            )
            if code in FINAL_CODES:
                break
        return Outcome(
            x=x,
            code=code,
            iterations=sum(a["iterations"] for a in attempts),
            evaluations=1,
            stats={"backend": attempts[-1]["route"], "attempts": attempts, "updated": changed},
            message=f"{attempts[-1]['route']}: {code}",
        )
