"""The declared optimisation problem: named variables, parameters, objective and constraints.

A :class:`Problem` is written once with CasADi symbolics (the single source of truth) and
handed to any back-end. Every inconsistency is caught here, at declaration time, with an error
that names the offending item.

``symbolics="sx"`` (the default) builds scalar graphs: fast to evaluate, cheap for small
problems. ``symbolics="mx"`` builds matrix graphs (linear solves, ``Function`` calls and maps,
kernel matrices, long horizons), where SX expansion explodes; every back-end takes both.
Constraints can be written with bounds (``subject_to("c", g, lower=1)``) or as a comparison
(``subject_to("c", g >= 1)``), not both.

Shapes follow numpy: ``()`` is a scalar, ``(n,)`` a vector, ``(r, c)`` a matrix. CasADi is
two-dimensional and column-major, so flat vectors are always built with ``order="F"``.

Quantities defined implicitly by linear systems (leg forces from ``G(p) f = w``, say) are declared
once with :meth:`Problem.linear_solve`. Derivative back-ends receive them *lifted*: extra variables
with the defining equations as equality constraints (sparse and fast for IPOPT). Sampling
back-ends receive them *reduced*: a batched numeric solve, never an equality.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from wellposed.errors import DeclarationError, UnknownNameError

Shape = tuple[int, ...]

# The kind a Problem gets when its author does not say: "sx", or what build(symbolics=) asks.
_DEFAULT_SYMBOLICS: contextvars.ContextVar[str] = contextvars.ContextVar("symbolics", default="sx")


@contextlib.contextmanager
def default_symbolics(symbolics: str) -> Iterator[None]:
    """Problems created inside (by a factory, say) default to ``symbolics`` ("sx" or "mx")."""
    token = _DEFAULT_SYMBOLICS.set(symbolics)
    try:
        yield
    finally:
        _DEFAULT_SYMBOLICS.reset(token)


Bound = float | Sequence[float] | np.ndarray


def _normalise_shape(name: str, shape: int | Sequence[int]) -> Shape:
    shape = (shape,) if isinstance(shape, int | np.integer) else tuple(shape)
    if len(shape) > 2:
        raise DeclarationError(f"'{name}': shape {shape} has more than two dimensions")
    if any(int(n) < 1 for n in shape):
        raise DeclarationError(f"'{name}': shape {shape} has a dimension below 1")
    return tuple(int(n) for n in shape)


def casadi_dims(shape: Shape) -> tuple[int, int]:
    """The (rows, columns) CasADi uses for a numpy shape."""
    if len(shape) == 0:
        return 1, 1
    if len(shape) == 1:
        return shape[0], 1
    return shape[0], shape[1]


def numpy_shape(expr: ca.SX) -> Shape:
    """The numpy shape of a CasADi expression: columns become a vector, 1x1 a scalar."""
    rows, cols = expr.shape
    if rows == 1 and cols == 1:
        return ()
    if cols == 1:
        return (rows,)
    return (rows, cols)


def flatten(values: Any, shape: Shape) -> np.ndarray:
    """Column-major flat copy of ``values`` (scalars broadcast to ``shape``)."""
    array = np.broadcast_to(np.asarray(values, dtype=float), shape)
    return np.asarray(array, dtype=float).flatten(order="F")


def unflatten(flat: np.ndarray, shape: Shape) -> np.ndarray | float:
    """Inverse of :func:`flatten`; a scalar shape gives a Python float."""
    if shape == ():
        return float(np.asarray(flat).reshape(-1)[0])
    return np.asarray(flat, dtype=float).reshape(shape, order="F")


def _bound_array(owner: str, which: str, value: Bound, shape: Shape) -> np.ndarray:
    if isinstance(value, ca.SX | ca.MX):
        raise DeclarationError(
            f"'{owner}': {which} is a CasADi expression; a variable's bounds and a parameter's "
            "value are numbers (a parameter as a constraint bound goes in subject_to)"
        )
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DeclarationError(
            f"'{owner}': {which} {value!r} is not a number or an array of numbers"
        ) from None
    try:
        flat = flatten(array, shape)
    except ValueError:
        raise DeclarationError(
            f"'{owner}': {which} has shape {array.shape} but '{owner}' has shape {shape}"
        ) from None
    if np.isnan(flat).any():
        index = int(np.flatnonzero(np.isnan(flat))[0])
        raise DeclarationError(f"'{owner}': {which} is NaN at element {index}")
    return flat


def _check_lower_upper(owner: str, lower: np.ndarray, upper: np.ndarray) -> None:
    bad = np.flatnonzero(lower > upper)
    if bad.size:
        i = int(bad[0])
        raise DeclarationError(
            f"'{owner}': lower bound {lower[i]:g} exceeds upper bound {upper[i]:g} at element {i}"
        )


def _is_open(bound: Any, side: int) -> bool:
    """Whether ``bound`` is the default open side (-inf for lower, +inf for upper)."""
    if isinstance(bound, ca.SX | ca.MX):
        return False
    array = np.asarray(bound, dtype=float)
    return bool(array.size and np.all(array == side * math.inf))


def _split_comparison(name: str, expr):
    """``(g, lower, upper)`` when ``expr`` is a comparison (``a <= b``, ``a >= b``, ``a == b``).

    CasADi writes ``a >= b`` as ``b <= a``. A constant side becomes the bound; otherwise the
    constraint is ``b - a >= 0`` (or ``== 0``). Returns None for an ordinary expression.
    """
    elements = [expr] if isinstance(expr, ca.MX) else [expr[i] for i in range(expr.numel())]
    ops = {e.op() if not e.is_constant() and not e.is_symbolic() else None for e in elements}
    comparisons = {ca.OP_LE, ca.OP_LT, ca.OP_EQ}
    if not ops & comparisons:
        return None
    if len(ops) != 1:
        raise DeclarationError(
            f"constraint '{name}' mixes comparisons and plain expressions (or different "
            "comparisons) across its elements; declare them as separate constraints"
        )
    op = ops.pop()
    if op == ca.OP_LT:
        raise DeclarationError(
            f"constraint '{name}' is a strict comparison (< or >); use <= or >= (a solver "
            "cannot keep a strict inequality)"
        )
    if isinstance(expr, ca.MX):
        left, right = expr.dep(0), expr.dep(1)
        if left.numel() == 1 and right.numel() > 1:
            left = ca.repmat(left, *right.shape)
        if right.numel() == 1 and left.numel() > 1:
            right = ca.repmat(right, *left.shape)
    else:
        shape = expr.shape
        left = ca.reshape(ca.vertcat(*[e.dep(0) for e in elements]), *shape)
        right = ca.reshape(ca.vertcat(*[e.dep(1) for e in elements]), *shape)
    equal = op == ca.OP_EQ
    if left.is_constant():  # constant <= g
        value = np.asarray(ca.evalf(left), dtype=float).reshape(numpy_shape(right), order="F")
        return right, value, (value if equal else math.inf)
    if right.is_constant():  # g <= constant
        value = np.asarray(ca.evalf(right), dtype=float).reshape(numpy_shape(left), order="F")
        return left, (value if equal else -math.inf), value
    return right - left, 0.0, (0.0 if equal else math.inf)


@dataclass
class Variable:
    """A named block of decision variables with box bounds and an initial guess."""

    name: str
    shape: Shape
    symbol: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    init: np.ndarray

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    @property
    def finite_box(self) -> bool:
        return bool(np.isfinite(self.lower).all() and np.isfinite(self.upper).all())


@dataclass
class Parameter:
    """A named constant that can be changed with :meth:`Problem.set` and re-solved."""

    name: str
    shape: Shape
    symbol: ca.SX
    value: np.ndarray  # flat, column-major

    @property
    def size(self) -> int:
        return self.value.size


@dataclass
class Constraint:
    """``lower <= expr <= upper`` elementwise; equal bounds make an equality."""

    name: str
    shape: Shape
    lower: np.ndarray
    upper: np.ndarray
    expr: ca.SX | None = None
    function: Callable[..., Any] | None = None
    vectorized: bool = False

    @property
    def size(self) -> int:
        return self.lower.size

    @property
    def symbolic(self) -> bool:
        return self.expr is not None


@dataclass
class Objective:
    expr: ca.SX | None = None
    function: Callable[..., Any] | None = None
    vectorized: bool = False

    @property
    def symbolic(self) -> bool:
        return self.function is None


@dataclass
class LinearSolve:
    """Unknowns ``Z[:, k]`` defined by ``matrices[k] @ Z[:, k] == rhs[k]`` for every block k."""

    name: str
    symbol: ca.SX  # (m, N)
    matrices: list[ca.SX]
    rhs: list[ca.SX]

    @property
    def block_size(self) -> int:
        return self.symbol.shape[0]

    @property
    def blocks(self) -> int:
        return self.symbol.shape[1]

    @property
    def size(self) -> int:
        return self.block_size * self.blocks


@dataclass
class Envelope:
    """``symbol[i] == max_j columns[i, j]``: the upper envelope of some expressions.

    Lifted (derivative back-ends): ``symbol`` becomes variables with ``columns[:, j] <= symbol``,
    which is exact when the objective is non-decreasing in ``symbol`` and the constraints bound it
    only from above (the usual epigraph argument). Reduced (swarms): the exact maximum.
    """

    name: str
    symbol: ca.SX  # (m, 1)
    columns: ca.SX  # (m, k)

    @property
    def size(self) -> int:
        return self.symbol.shape[0]


@dataclass
class Problem:
    """A declared optimisation problem.

    Example:
        >>> import wellposed as wp
        >>> p = wp.Problem("rosenbrock")
        >>> x = p.variable("x", 2, lower=-5, upper=5)
        >>> p.minimize((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2)
        >>> wp.solve(p, "ipopt").objective < 1e-10
        True
    """

    name: str
    description: str = ""
    options: dict[str, Any] = field(default_factory=dict)  # factory keyword arguments
    symbolics: str | None = None  # "sx" (scalar graphs) or "mx" (matrix graphs); None: default

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise DeclarationError("a problem needs a non-empty name")
        if self.symbolics is None:
            self.symbolics = _DEFAULT_SYMBOLICS.get()
        if self.symbolics not in ("sx", "mx"):
            raise DeclarationError(
                f"problem '{self.name}': symbolics must be 'sx' or 'mx', got {self.symbolics!r}"
            )
        self.kind = ca.SX if self.symbolics == "sx" else ca.MX
        self.variables: dict[str, Variable] = {}
        self.parameters: dict[str, Parameter] = {}
        self.constraints: dict[str, Constraint] = {}
        self.linear_solves: dict[str, LinearSolve] = {}
        self.envelopes: dict[str, Envelope] = {}
        self.objective = Objective(expr=self.kind(0.0))
        self._objective_declared = False
        # A known solution, when the literature gives one: {"objective": f*, "x": {name: x*}}.
        self.reference: dict[str, Any] | None = None
        # Whatever the factory wants to hand on (a model, a layout, sample times...).
        self.metadata: dict[str, Any] = {}
        self._version = 0  # bumped by every declaration; compiled forms check it
        self._values_version = 0  # bumped by every set(); the flat parameter vector checks it
        self._compiled = None

    # ------------------------------------------------------------------ declaration
    def _claim(self, kind: str, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise DeclarationError(f"a {kind} needs a non-empty string name, got {name!r}")
        if kind == "constraint":
            taken = self.constraints
        else:
            taken = {**self.variables, **self.parameters, **self.linear_solves, **self.envelopes}
        if name in taken:
            raise DeclarationError(f"problem '{self.name}': {kind} name '{name}' is already used")
        self._version += 1

    def variable(
        self,
        name: str,
        shape: int | Sequence[int] = (),
        lower: Bound = -math.inf,
        upper: Bound = math.inf,
        init: Bound | None = None,
    ) -> ca.SX:
        """Declare a block of decision variables and return its symbol."""
        shape = _normalise_shape(name, shape)
        self._claim("variable", name)
        lo = _bound_array(name, "lower", lower, shape)
        hi = _bound_array(name, "upper", upper, shape)
        _check_lower_upper(name, lo, hi)
        if init is None:
            finite = np.isfinite(lo) & np.isfinite(hi)
            start = np.clip(0.0, lo, hi)
            start[finite] = 0.5 * (lo[finite] + hi[finite])
        else:
            start = _bound_array(name, "init", init, shape)
            outside = np.flatnonzero((start < lo) | (start > hi))
            if outside.size:
                i = int(outside[0])
                raise DeclarationError(
                    f"'{name}': init {start[i]:g} lies outside [{lo[i]:g}, {hi[i]:g}] "
                    f"at element {i}"
                )
        symbol = self.kind.sym(name, *casadi_dims(shape))
        self.variables[name] = Variable(name, shape, symbol, lo, hi, start)
        return symbol

    def parameter(self, name: str, default: Bound) -> ca.SX:
        """Declare a named parameter with its default value and return its symbol."""
        value = np.asarray(default, dtype=float)
        shape = _normalise_shape(name, value.shape)
        self._claim("parameter", name)
        flat = _bound_array(name, "default", value, shape)
        if not np.isfinite(flat).all():
            raise DeclarationError(f"parameter '{name}': default must be finite")
        symbol = self.kind.sym(name, *casadi_dims(shape))
        self.parameters[name] = Parameter(name, shape, symbol, flat)
        return symbol

    def linear_solve(self, name: str, matrices: Sequence[ca.SX], rhs: Sequence[ca.SX]) -> ca.SX:
        """Declare unknowns ``Z`` (m x N) with ``matrices[k] @ Z[:, k] == rhs[k]``.

        ``matrices`` and ``rhs`` may depend on variables and parameters only. Returns the
        symbol ``Z``, usable in the objective and constraints like a variable.
        """
        if len(matrices) == 0 or len(matrices) != len(rhs):
            raise DeclarationError(
                f"linear solve '{name}': need as many matrices as right-hand sides "
                f"(got {len(matrices)} and {len(rhs)})"
            )
        matrices = [self._as_sx(f"linear solve '{name}'", a) for a in matrices]
        rhs = [ca.vec(self._as_sx(f"linear solve '{name}'", b)) for b in rhs]
        m = matrices[0].shape[0]
        for k, (a, b) in enumerate(zip(matrices, rhs, strict=True)):
            if a.shape != (m, m) or b.shape != (m, 1):
                raise DeclarationError(
                    f"linear solve '{name}': block {k} has matrix {a.shape} and right-hand "
                    f"side {b.shape}; expected ({m}, {m}) and ({m}, 1)"
                )
        self._check_free(f"linear solve '{name}'", [*matrices, *rhs], allow_implicit=False)
        self._claim("linear solve", name)
        symbol = self.kind.sym(name, m, len(matrices))
        self.linear_solves[name] = LinearSolve(name, symbol, matrices, rhs)
        return symbol

    def epigraph(self, name: str, expr: ca.SX) -> ca.SX:
        """Declare ``t = max(expr)`` over all elements of ``expr`` and return the scalar ``t``.

        For peak quantities (``minimize peak |f|``): IPOPT gets ``t`` as a variable with
        ``expr <= t`` (smooth, exact at the optimum when the objective is non-decreasing in
        ``t``); a swarm evaluates the exact maximum and searches no extra dimension.
        """
        expr = ca.vec(self._as_sx(f"epigraph '{name}'", expr))
        return self._envelope(name, expr.T)[0]

    def positive_part(self, name: str, expr: ca.SX) -> ca.SX:
        """Declare ``s = max(expr, 0)`` elementwise and return ``s`` (shaped as a column).

        For costs that count only the positive side (actuator power with no regeneration):
        IPOPT gets ``s >= 0, s >= expr`` (exact when minimised), a swarm the exact value.
        """
        expr = ca.vec(self._as_sx(f"positive part '{name}'", expr))
        return self._envelope(name, ca.horzcat(expr, self.kind.zeros(expr.shape[0])))

    def _envelope(self, name: str, columns: ca.SX) -> ca.SX:
        self._check_free(f"'{name}'", [columns], allow_envelopes=False)
        self._claim("envelope", name)
        symbol = self.kind.sym(name, columns.shape[0], 1)
        self.envelopes[name] = Envelope(name, symbol, columns)
        return symbol

    def minimize(self, objective: ca.SX | float | Callable[..., Any], vectorized: bool = False):
        """Set the objective: a scalar CasADi expression, or a numpy callable (black box).

        A callable receives the variables as keyword arrays (with a leading batch axis when
        ``vectorized``) and returns a float (or one per batch row). A problem has one
        objective: a second call is an error.
        """
        if self._objective_declared:
            raise DeclarationError(
                f"problem '{self.name}' already has an objective; minimize() is called once "
                "(sum the terms into one expression)"
            )
        if callable(objective) and not isinstance(objective, ca.SX | ca.MX | ca.DM):
            self.objective = Objective(function=objective, vectorized=vectorized)
        else:
            expr = self._as_sx("objective", objective)
            if expr.numel() != 1:
                raise DeclarationError(
                    f"problem '{self.name}': the objective must be scalar, got shape {expr.shape}"
                )
            self._check_free("objective", [expr])
            self.objective = Objective(expr=expr)
        self._objective_declared = True
        self._version += 1

    def subject_to(
        self,
        name: str,
        expr: ca.SX | Callable[..., Any],
        lower: Bound = -math.inf,
        upper: Bound = math.inf,
        vectorized: bool = False,
        shape: int | Sequence[int] | None = None,
    ) -> None:
        """Declare the named constraint ``lower <= expr <= upper`` (elementwise).

        ``expr`` may also be a comparison (``g >= 1``, ``g <= h``, ``g == 0``), which gives the
        bounds itself; then ``lower`` and ``upper`` must be left out. A bound may be an
        expression of parameters when the other side is open (``upper=limit``): the constraint
        becomes ``expr - limit <= 0``. ``expr`` may be a numpy callable of the variables (black
        box); give its output ``shape`` unless it is a scalar.
        """
        if callable(expr) and not isinstance(expr, ca.SX | ca.MX | ca.DM):
            out_shape = _normalise_shape(name, () if shape is None else shape)
            function, symbolic = expr, None
        else:
            symbolic = self._as_sx(f"constraint '{name}'", expr)
            comparison = _split_comparison(name, symbolic)
            if comparison is not None:
                if not (_is_open(lower, -1) and _is_open(upper, 1)):
                    raise DeclarationError(
                        f"constraint '{name}' is a comparison and also has lower=/upper=; "
                        "give the bounds one way (subject_to(name, g >= 1) or "
                        "subject_to(name, g, lower=1))"
                    )
                symbolic, lower, upper = comparison
            symbolic, lower, upper = self._symbolic_bounds(name, symbolic, lower, upper)
            out_shape = numpy_shape(symbolic)
            self._check_free(f"constraint '{name}'", [symbolic])
            symbolic, function = ca.vec(symbolic), None
        lo = _bound_array(name, "lower", lower, out_shape)
        hi = _bound_array(name, "upper", upper, out_shape)
        _check_lower_upper(name, lo, hi)
        if not (np.isfinite(lo) | np.isfinite(hi)).all():
            raise DeclarationError(f"constraint '{name}': some elements have no finite bound")
        self._claim("constraint", name)
        self.constraints[name] = Constraint(
            name, out_shape, lo, hi, expr=symbolic, function=function, vectorized=vectorized
        )

    def set(self, **values: Bound) -> Problem:
        """Change parameter values; the next solve uses them without rebuilding anything."""
        for name, value in values.items():
            if name not in self.parameters:
                known = ", ".join(self.parameters) or "none"
                raise UnknownNameError(
                    f"problem '{self.name}' has no parameter '{name}' (parameters: {known})"
                )
            parameter = self.parameters[name]
            if isinstance(value, np.ndarray) and value.shape == parameter.shape:
                flat = value.flatten(order="F")  # the hot path of re-solves: one copy
                if flat.dtype != np.float64:
                    flat = flat.astype(float)
            elif isinstance(value, float | int) and parameter.shape == ():
                flat = np.array([float(value)])
            else:
                flat = _bound_array(name, "value", value, parameter.shape)
            # the cheap test: NaN and inf propagate into the dot product; entries beyond 1e154
            # overflow it (numpy warns) and take the full test
            if not math.isfinite(flat.dot(flat)) and not np.isfinite(flat).all():
                raise DeclarationError(f"parameter '{name}': value must be finite")
            parameter.value = flat
        self._values_version += 1
        return self

    # ------------------------------------------------------------------ inspection
    @property
    def is_symbolic(self) -> bool:
        """True when every piece is a CasADi expression (derivatives available)."""
        return self.objective.symbolic and all(c.symbolic for c in self.constraints.values())

    def parameter_values(self) -> dict[str, np.ndarray | float]:
        return {n: unflatten(p.value, p.shape) for n, p in self.parameters.items()}

    def compiled(self):
        """The compiled (CasADi Function) form, rebuilt only when the declaration changed."""
        compiled = self._compiled
        if compiled is not None and compiled.version == self._version:
            return compiled  # the re-solve path: no import statement on it
        from wellposed.problems.compiled import CompiledProblem

        self._compiled = CompiledProblem(self)
        return self._compiled

    def summary(self) -> str:
        lines = [f"problem {self.name}" + (f": {self.description}" if self.description else "")]
        for v in self.variables.values():
            lines.append(f"  variable   {v.name} {v.shape or 'scalar'}")
        for p in self.parameters.values():
            value = unflatten(p.value, p.shape)
            lines.append(f"  parameter  {p.name} = {value}")
        for s in self.linear_solves.values():
            lines.append(f"  implicit   {s.name} ({s.block_size} x {s.blocks}) by linear solve")
        for e in self.envelopes.values():
            lines.append(f"  implicit   {e.name} ({e.size}) as a maximum (epigraph)")
        for c in self.constraints.values():
            lines.append(f"  constraint {c.name} {c.shape or 'scalar'}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ helpers
    def _symbolic_bounds(self, name: str, expr, lower, upper):
        """Move a bound that is an expression (of parameters) into the constraint."""
        symbolic = [isinstance(b, ca.SX | ca.MX) for b in (lower, upper)]
        if not any(symbolic):
            return expr, lower, upper
        if all(symbolic) or not (_is_open(upper, 1) if symbolic[0] else _is_open(lower, -1)):
            raise DeclarationError(
                f"constraint '{name}': an expression as a bound needs the other side open; "
                "declare two constraints (one with lower=, one with upper=)"
            )
        bound = self._as_sx(f"constraint '{name}' bound", lower if symbolic[0] else upper)
        if bound.numel() not in (1, expr.numel()):
            raise DeclarationError(
                f"constraint '{name}': bound has shape {bound.shape}, expression {expr.shape}"
            )
        if ca.depends_on(bound, ca.vertcat(*[ca.vec(v.symbol) for v in self.variables.values()])):
            raise DeclarationError(
                f"constraint '{name}': a bound may depend on parameters only; move the "
                "variables into the expression"
            )
        if bound.numel() == 1 and expr.numel() > 1:
            bound = ca.repmat(bound, *expr.shape)
        shifted = expr - ca.reshape(bound, *expr.shape)
        return (shifted, 0.0, math.inf) if symbolic[0] else (shifted, -math.inf, 0.0)

    def _as_sx(self, what: str, expr: Any) -> ca.SX:
        """``expr`` as this problem's kind of symbolics (SX or MX); numbers convert."""
        other = ca.MX if self.kind is ca.SX else ca.SX
        if isinstance(expr, other):
            raise DeclarationError(
                f"{what}: {other.__name__} expression in a problem declared with "
                f"symbolics='{self.symbolics}'; build it from the problem's own symbols"
            )
        try:
            return self.kind(expr)
        except (NotImplementedError, TypeError, RuntimeError):
            raise DeclarationError(
                f"{what}: expected a CasADi expression or number, got {type(expr).__name__}"
            ) from None

    def _check_free(
        self,
        what: str,
        exprs: list[ca.SX],
        allow_implicit: bool = True,
        allow_envelopes: bool = True,
    ) -> None:
        inputs = [v.symbol for v in self.variables.values()]
        inputs += [p.symbol for p in self.parameters.values()]
        if allow_implicit:
            inputs += [s.symbol for s in self.linear_solves.values()]
        if allow_implicit and allow_envelopes:
            inputs += [e.symbol for e in self.envelopes.values()]
        function = ca.Function("check", [ca.vec(s) for s in inputs], exprs, {"allow_free": True})
        if function.has_free():
            free = function.free_sx() if self.kind is ca.SX else function.free_mx()
            names = sorted({str(s) for s in free})
            raise DeclarationError(
                f"{what} depends on symbols this problem does not declare: {', '.join(names)}"
            )
