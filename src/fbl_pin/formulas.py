"""Symbolic expressions as readable mathematics: CasADi SX → SymPy → LaTeX.

fbl_pin's Lie derivatives and laws are CasADi SX graphs built from Pinocchio's algorithms
(:mod:`fbl_pin.lie`). To read them as formulas, :func:`casadi_to_sympy` replays a CasADi
Function's instruction list (``n_instructions``, ``instruction_id``, ``instruction_input``,
``instruction_output``, ``instruction_constant``) with SymPy objects in place of numbers,
and :func:`simplify_trig` brings the result to a short, canonical form. :func:`lie_formulas`
does both for an :class:`~fbl_pin.lie.OutputLinearization`, with the bodies' masses as
symbols m_1, m_2, ... and the geometry (lengths, centres of mass, gravity) as the URDF's
numbers, written as exact fractions.

SymPy is needed only here (a test and documentation dependency, ``pip install sympy``);
it is imported when a function of this module is first called.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidArgument, MissingDependency
from .lie import OutputLinearization

if TYPE_CHECKING:  # pragma: no cover - typing only
    import sympy

#: Largest denominator tried when a floating-point constant is written as a fraction.
MAX_DENOMINATOR = 10**6

#: What to install when SymPy is missing.
INSTALL_HINT = "install it with `pip install sympy` (or `pip install fbl_pin[dev]`)"


def _sympy() -> Any:
    """Import SymPy, or raise :class:`MissingDependency` with the install hint."""
    try:
        return importlib.import_module("sympy")
    except ImportError as error:
        raise MissingDependency(
            f"fbl_pin.formulas needs SymPy to turn CasADi expressions into formulas; {INSTALL_HINT}"
        ) from error


def _operations(sp: Any) -> dict[int, tuple[int, Callable[..., Any]]]:
    """CasADi operation code -> (number of operands, SymPy equivalent)."""
    return {
        ca.OP_ASSIGN: (1, lambda a: a),
        ca.OP_NEG: (1, lambda a: -a),
        ca.OP_TWICE: (1, lambda a: 2 * a),
        ca.OP_SQ: (1, lambda a: a**2),
        ca.OP_INV: (1, lambda a: 1 / a),
        ca.OP_SQRT: (1, sp.sqrt),
        ca.OP_EXP: (1, sp.exp),
        ca.OP_LOG: (1, sp.log),
        ca.OP_SIN: (1, sp.sin),
        ca.OP_COS: (1, sp.cos),
        ca.OP_TAN: (1, sp.tan),
        ca.OP_ASIN: (1, sp.asin),
        ca.OP_ACOS: (1, sp.acos),
        ca.OP_ATAN: (1, sp.atan),
        ca.OP_SINH: (1, sp.sinh),
        ca.OP_COSH: (1, sp.cosh),
        ca.OP_TANH: (1, sp.tanh),
        ca.OP_FABS: (1, sp.Abs),
        ca.OP_SIGN: (1, sp.sign),
        ca.OP_NOT: (1, sp.Not),
        ca.OP_ADD: (2, lambda a, b: a + b),
        ca.OP_SUB: (2, lambda a, b: a - b),
        ca.OP_MUL: (2, lambda a, b: a * b),
        ca.OP_DIV: (2, lambda a, b: a / b),
        ca.OP_POW: (2, lambda a, b: a**b),
        ca.OP_CONSTPOW: (2, lambda a, b: a**b),
        ca.OP_ATAN2: (2, sp.atan2),
        ca.OP_FMIN: (2, sp.Min),
        ca.OP_FMAX: (2, sp.Max),
        ca.OP_EQ: (2, sp.Eq),
        ca.OP_NE: (2, sp.Ne),
        ca.OP_LT: (2, sp.Lt),
        ca.OP_LE: (2, sp.Le),
        ca.OP_AND: (2, sp.And),
        ca.OP_OR: (2, sp.Or),
        # if_else_zero(c, x) = x where c holds, else 0
        ca.OP_IF_ELSE_ZERO: (2, lambda c, x: sp.Piecewise((x, c), (0, True))),
    }


def _operation_name(code: int) -> str:
    names = [name for name in dir(ca) if name.startswith("OP_") and getattr(ca, name) == code]
    return names[0] if names else f"operation code {code}"


def exact_constant(value: float) -> Any:
    """A floating-point constant as SymPy: the simplest fraction equal to it, else a Float.

    URDF numbers such as 1.5 or 9.81 and their products arrive as doubles; the fraction
    with denominator at most :data:`MAX_DENOMINATOR` that rounds to the same double is
    taken to be the number meant (3/2, 981/100), so that simplification is exact.
    """
    sp = _sympy()
    if not math.isfinite(value):
        return sp.nan if math.isnan(value) else (sp.oo if value > 0 else -sp.oo)
    fraction = Fraction(value).limit_denominator(MAX_DENOMINATOR)
    if float(fraction) == value:
        return sp.Rational(fraction.numerator, fraction.denominator)
    return sp.Float(value)


def casadi_to_sympy(function: ca.Function, arguments: Mapping[str, Any]) -> dict[str, sympy.Matrix]:
    """Evaluate a CasADi SX Function on SymPy arguments, instruction by instruction.

    Parameters
    ----------
    function : casadi.Function
        An SX Function (``casadi.Function(name, [x, ...], [y, ...], names_in, names_out)``).
    arguments : mapping of str to sequence or sympy.Matrix
        One entry per input port, by name: the port's entries (column-major, as many as the
        port has elements) as SymPy expressions or numbers.

    Returns
    -------
    dict of str to sympy.Matrix
        Each output port, with its shape; structural zeros are 0.

    Raises
    ------
    InvalidArgument
        If ``function`` is not an SX Function, an input port is missing, unknown or has the
        wrong number of entries, or the graph holds an operation with no SymPy equivalent
        (the message names it).
    MissingDependency
        If SymPy is not installed.
    """
    sp = _sympy()
    if not isinstance(function, ca.Function) or not function.is_a("SXFunction"):
        raise InvalidArgument(
            f"function must be a casadi.Function of SX expressions; got {function!r}"
        )
    names = list(function.name_in())
    unknown = sorted(set(arguments) - set(names))
    missing = [name for name in names if name not in arguments]
    if unknown or missing:
        raise InvalidArgument(
            f"arguments must name the ports {names} of {function.name()!r}; "
            f"missing {missing}, unknown {unknown}"
        )
    inputs = [_port_entries(function, i, arguments[name], sp) for i, name in enumerate(names)]
    operations = _operations(sp)
    outputs = [[sp.S.Zero] * function.nnz_out(i) for i in range(function.n_out())]
    work: dict[int, Any] = {}
    for k in range(function.n_instructions()):
        code = function.instruction_id(k)
        operands, results = function.instruction_input(k), function.instruction_output(k)
        if code == ca.OP_INPUT:  # operands: [input port, nonzero]
            work[results[0]] = inputs[operands[0]][operands[1]]
        elif code == ca.OP_OUTPUT:  # results: [output port, nonzero]
            outputs[results[0]][results[1]] = work[operands[0]]
        elif code == ca.OP_CONST:
            work[results[0]] = exact_constant(float(function.instruction_constant(k)))
        elif code in operations:
            arity, operation = operations[code]
            work[results[0]] = operation(*(work[w] for w in operands[:arity]))
        else:
            raise InvalidArgument(
                f"{function.name()!r} uses the CasADi operation {_operation_name(code)}, which "
                "has no SymPy translation here; supported: "
                + ", ".join(sorted(_operation_name(c) for c in operations))
            )
    matrices = {}
    for i, name in enumerate(function.name_out()):
        sparsity = function.sparsity_out(i)
        matrix = sp.zeros(sparsity.size1(), sparsity.size2())
        rows, columns = sparsity.get_triplet()
        for nonzero, (row, column) in enumerate(zip(rows, columns, strict=True)):
            matrix[row, column] = outputs[i][nonzero]
        matrices[name] = matrix
    return matrices


def _port_entries(function: ca.Function, port: int, value: Any, sp: Any) -> list[Any]:
    """The SymPy value of each structural nonzero of input ``port``."""
    sparsity = function.sparsity_in(port)
    rows_count = sparsity.size1()
    if isinstance(value, sp.MatrixBase):
        entries = list(value.T)  # column-major, as CasADi stores a dense matrix
    elif isinstance(value, str) or not hasattr(value, "__iter__"):
        entries = [value]
    else:
        entries = list(value)
    if len(entries) != sparsity.numel():
        raise InvalidArgument(
            f"argument {function.name_in(port)!r} has the wrong number of entries; expected "
            f"{sparsity.numel()} instead of {len(entries)}"
        )
    rows, columns = sparsity.get_triplet()
    try:
        return [sp.sympify(entries[r + c * rows_count]) for r, c in zip(rows, columns, strict=True)]
    except (sp.SympifyError, TypeError) as error:
        raise InvalidArgument(
            f"argument {function.name_in(port)!r} must hold SymPy expressions or numbers; "
            f"got {value!r}"
        ) from error


def sx_to_sympy(expression: ca.SX, arguments: Sequence[tuple[ca.SX, Any]]) -> sympy.Matrix:
    """An SX expression as a SymPy matrix, with each symbol of ``arguments`` replaced.

    Parameters
    ----------
    expression : casadi.SX
        The expression.
    arguments : sequence of (casadi.SX, sequence)
        Pairs of a purely symbolic SX (e.g. ``casadi.SX.sym("q", 2)``) and the SymPy
        entries that stand for it. Every symbol of ``expression`` must be covered.

    Raises
    ------
    InvalidArgument
        If a symbol of ``expression`` is not in ``arguments``, an argument is not purely
        symbolic, or the expression holds an operation with no SymPy translation.
    """
    _sympy()
    if not isinstance(expression, ca.SX):
        raise InvalidArgument(f"expression must be a casadi.SX; got {type(expression).__name__}")
    symbols = [symbol for symbol, _ in arguments]
    try:
        function = ca.Function(
            "expression",
            symbols,
            [expression],
            [f"i{i}" for i in range(len(symbols))],
            ["y"],
        )
    except RuntimeError as error:
        raise InvalidArgument(
            "every symbol of expression must be one of the purely symbolic arguments: "
            f"{str(error).splitlines()[-1]}"
        ) from error
    values = {f"i{i}": value for i, (_, value) in enumerate(arguments)}
    return casadi_to_sympy(function, values)["y"]


def simplify_trig(expression: Any) -> Any:
    """Simplify a rational function of sines and cosines to a canonical form.

    The expression is expanded (``sin(a + b)``, ``cos(2 a)`` into products of sines and
    cosines of single symbols) and written as one fraction in s_i = sin x_i, c_i = cos x_i.
    Numerator and denominator are then reduced modulo s_i² + c_i² − 1 (a Gröbner basis of
    that ideal), once eliminating s_i² and once c_i²; the shorter result is returned.

    A numerator that vanishes wherever every s_i² + c_i² = 1 lies in that ideal and
    reduces to exactly 0. Two such expressions are therefore equal as functions exactly
    when their difference simplifies to 0: an exact test, like ``sympy.trigsimp``'s
    answer 0 but some 20x faster on the Lie derivatives of an arm.

    Parameters
    ----------
    expression : sympy.Expr or sympy.Matrix
        The expression, or a matrix simplified entry by entry.
    """
    sp = _sympy()
    if isinstance(expression, sp.MatrixBase):
        return expression.applyfunc(simplify_trig)
    expanded = sp.expand_trig(sp.sympify(expression))
    if expanded.has(sp.Piecewise):  # conditions (e.g. a mass that may be 0): the general way
        return sp.simplify(expanded)
    angles = sorted(
        {atom.args[0] for atom in expanded.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key
    )
    if any(not angle.is_Symbol for angle in angles):
        return sp.cancel(expanded)
    sines = [sp.Dummy(f"s_{angle}") for angle in angles]
    cosines = [sp.Dummy(f"c_{angle}") for angle in angles]
    algebraic = expanded.subs(
        {sp.sin(a): s for a, s in zip(angles, sines, strict=True)}
        | {sp.cos(a): c for a, c in zip(angles, cosines, strict=True)}
    )
    numerator, denominator = sp.fraction(sp.cancel(sp.together(algebraic)))
    if not sines:
        return sp.factor(sp.cancel(numerator / denominator))
    circle = [s**2 + c**2 - 1 for s, c in zip(sines, cosines, strict=True)]
    others = sorted(algebraic.free_symbols - set(sines) - set(cosines), key=str)
    back = {s: sp.sin(a) for a, s in zip(angles, sines, strict=True)}
    back |= {c: sp.cos(a) for a, c in zip(angles, cosines, strict=True)}
    candidates = []
    # Reduce the sines' squares away, then the cosines'; keep the shorter of the two.
    for generators in ([*sines, *cosines, *others], [*cosines, *sines, *others]):
        top = sp.reduced(sp.expand(numerator), circle, *generators)[1]
        bottom = sp.reduced(sp.expand(denominator), circle, *generators)[1]
        candidates.append(sp.factor(sp.cancel(top / bottom)).subs(back))
    return min(candidates, key=sp.count_ops)


@dataclass(frozen=True)
class LieFormulas:
    """The Lie derivatives of an output as SymPy formulas (thesis eq. 4.56-4.61 for y = q).

    Attributes
    ----------
    q : tuple of sympy.Symbol
        Joint positions q_1 ... q_n [rad].
    dq : tuple of sympy.Symbol
        Joint velocities q̇_1 ... q̇_n [rad/s].
    masses : tuple of sympy.Symbol
        Mass m_i [kg] of each body that has one, numbered by joint (positive symbols).
    params : sympy.Matrix, shape (10 nb, 1)
        Pinocchio's inertial parameters of the bodies in terms of ``masses``: each body's
        URDF parameters scaled by m_i / (its URDF mass), so centres of mass and gyration
        radii keep the URDF's values [kg, kg m, kg m²].
    h, Lf_h, Lg_h, Lf2_h, Lg_Lf_h : sympy.Matrix
        y = h(x), L_f h, L_g h, L_f² h and L_g L_f h; present up to the relative degree
        (L_f² h and L_g L_f h are ``None`` for an output of relative degree 1).
    decoupling, drift : sympy.Matrix
        A(x) and b(x) of y^(r) = b + A u.
    """

    q: tuple[Any, ...]
    dq: tuple[Any, ...]
    masses: tuple[Any, ...]
    params: Any
    h: Any
    Lf_h: Any
    Lg_h: Any
    Lf2_h: Any
    Lg_Lf_h: Any
    decoupling: Any
    drift: Any

    def arguments(self) -> dict[str, Any]:
        """The SymPy values of the ports (q, v, params) of an expression of the arm."""
        return {"q": list(self.q), "v": list(self.dq), "params": list(self.params)}

    def law(self, law: ca.Function, simplify: bool = True) -> sympy.Matrix:
        """Torque τ of a registered law at the outer-loop command w = v, as a formula.

        The law's ports (q, v, y_d, dy_d, ddy_d, kp, kv, params) are set so that its outer
        loop w = ÿ_d + K_D (ẏ_d − ẏ) + K_p (y_d − y) equals new symbols v_1 ... v_m:
        y_d = h(q) + v, K_p = 1, K_D = 0, ÿ_d = 0. The result is then directly comparable
        with the thesis's u = (L_g L_f h)⁻¹ (v − L_f² h) (eq. 4.29, 4.34).

        Parameters
        ----------
        law : casadi.Function
            A law with those ports, e.g. ``FeedbackLinearization(robot).law``.
        simplify : bool
            Apply :func:`simplify_trig` to each entry.

        Returns
        -------
        sympy.Matrix
            τ [N m] in terms of q, q̇, the masses and v.
        """
        sp = _sympy()
        m = len(self.h)
        command = sp.symbols(f"v_1:{m + 1}", real=True)
        arguments = self.arguments() | {
            "y_d": [h + v for h, v in zip(self.h, command, strict=True)],
            "dy_d": [0] * m,
            "ddy_d": [0] * m,
            "kp": [1] * m,
            "kv": [0] * m,
        }
        tau = casadi_to_sympy(law, arguments)["tau"]
        return simplify_trig(tau) if simplify else tau

    def latex(self, name: str, expression: Any | None = None) -> str:
        """LaTeX ``label = ...`` of an attribute (e.g. ``"Lg_Lf_h"``) or of ``expression``.

        Each entry is written as one fraction whose numerator is grouped by the monomials
        of the velocities and other non-angle, non-mass symbols (``group_terms``), e.g.
        L_f² h(1) = (... q̇_1² + ... q̇_1 q̇_2 + ... + gravity terms) / (m_1 + m_2 sin² q_2).

        Parameters
        ----------
        name : str
            An attribute of this object, or the label of ``expression`` (LaTeX).
        expression : sympy.Expr or sympy.Matrix, optional
            Show this instead of an attribute (e.g. the result of :meth:`law`).
        """
        sp = _sympy()
        labels = {
            "h": "h",
            "Lf_h": "L_f h",
            "Lg_h": "L_g h",
            "Lf2_h": "L_f^2 h",
            "Lg_Lf_h": "L_g L_f h",
            "decoupling": "A",
            "drift": "b",
        }
        if expression is None:
            if name not in labels or getattr(self, name) is None:
                present = [key for key in labels if getattr(self, key) is not None]
                raise InvalidArgument(f"name must be one of {present}; got {name!r}")
            expression, name = getattr(self, name), labels[name]
        fixed = set(self.q) | set(self.masses)
        if isinstance(expression, sp.MatrixBase):
            shown = expression.applyfunc(lambda entry: group_terms(entry, fixed))
        else:
            shown = group_terms(expression, fixed)
        return f"{name} = {sp.latex(shown)}"


def group_terms(expression: Any, fixed: set[Any] | frozenset[Any] = frozenset()) -> Any:
    """``expression`` as numerator / denominator, the numerator grouped by monomials.

    The monomials are those of the free symbols not in ``fixed`` (for a Lie derivative:
    the velocities, with the angles and masses fixed); each one's coefficient is factored
    and its trigonometric products are recombined (``sympy.trigsimp``), so that e.g.
    sin q_1 sin q_2 − cos q_1 cos q_2 reads −cos(q_1 + q_2). The value is unchanged.
    """
    sp = _sympy()
    numerator, denominator = sp.fraction(sp.together(sp.sympify(expression)))
    variables = sorted(numerator.free_symbols - set(fixed), key=str)
    if not variables:
        return sp.trigsimp(sp.factor(numerator)) / sp.factor(denominator)
    polynomial = sp.Poly(sp.expand(numerator), *variables)
    grouped = sp.Add(
        *(
            sp.trigsimp(sp.factor(coefficient))
            * sp.Mul(*(v**k for v, k in zip(variables, powers, strict=True)))
            for powers, coefficient in polynomial.terms()
        )
    )
    return grouped / sp.factor(denominator)


def mass_parameters(
    nominal_params: Sequence[float] | NDArray[np.float64],
) -> tuple[tuple[Any, ...], Any]:
    """Inertial parameters as functions of one mass symbol per body.

    Parameters
    ----------
    nominal_params : sequence of float, length 10 nb
        Pinocchio's dynamic parameters of each body [m, m c, I] from the URDF.

    Returns
    -------
    masses : tuple of sympy.Symbol
        m_i for each body with a positive mass (numbered from 1 in joint order).
    params : sympy.Matrix
        Each body's parameters times m_i / m_i,URDF (a massless body keeps zeros).
    """
    sp = _sympy()
    values = [float(value) for value in nominal_params]
    if len(values) % 10:
        raise InvalidArgument(
            f"nominal_params must hold 10 values per body; got {len(values)} values"
        )
    masses, entries = [], []
    for body in range(len(values) // 10):
        block = values[10 * body : 10 * body + 10]
        if block[0] <= 0.0:
            entries += [exact_constant(value) for value in block]
            continue
        mass = sp.Symbol(f"m_{body + 1}", positive=True)
        masses.append(mass)
        entries += [mass * exact_constant(value / block[0]) for value in block]
    return tuple(masses), sp.Matrix(entries)


def lie_formulas(linearization: OutputLinearization, simplify: bool = True) -> LieFormulas:
    """The Lie derivatives of ``linearization`` as SymPy formulas.

    The masses are symbols; lengths, centres of mass and gravity are the robot's URDF
    numbers as exact fractions (the kinematic tree is fixed in the symbolic kernel).

    Parameters
    ----------
    linearization : OutputLinearization
        E.g. ``OutputLinearization.of(system, system.joint_output())``.
    simplify : bool
        Apply :func:`simplify_trig` to each entry (a few seconds for two links).

    Raises
    ------
    InvalidArgument
        If ``linearization`` is not an :class:`~fbl_pin.lie.OutputLinearization`.
    MissingDependency
        If SymPy is not installed.
    """
    sp = _sympy()
    if not isinstance(linearization, OutputLinearization):
        raise InvalidArgument(
            f"linearization must be an OutputLinearization; got {type(linearization).__name__}"
        )
    system = linearization.system
    n = system.n
    q = sp.symbols(f"q_1:{n + 1}", real=True)
    dq = sp.symbols(f"qdot_1:{n + 1}", real=True)
    masses, params = mass_parameters(system.nominal_params)
    expressions = {
        "h": linearization.h,
        "Lf_h": linearization.lie_f[1],
        "Lg_h": linearization.lie_g_lie_f[0],
        "decoupling": linearization.decoupling,
        "drift": linearization.drift,
    }
    if len(linearization.lie_f) > 2:
        expressions["Lf2_h"] = linearization.lie_f[2]
    if len(linearization.lie_g_lie_f) > 1:
        expressions["Lg_Lf_h"] = linearization.lie_g_lie_f[1]
    matrices = casadi_to_sympy(
        linearization.function("lie_formulas", expressions),
        {"q": list(q), "v": list(dq), "params": list(params)},
    )
    if simplify:
        simplified: dict[Any, Any] = {}  # y = q repeats L_g L_f h as A and L_f² h as b
        for name, matrix in matrices.items():
            key = sp.ImmutableMatrix(matrix)
            if key not in simplified:
                simplified[key] = simplify_trig(matrix)
            matrices[name] = simplified[key]
    return LieFormulas(
        q=tuple(q),
        dq=tuple(dq),
        masses=masses,
        params=params,
        h=matrices["h"],
        Lf_h=matrices["Lf_h"],
        Lg_h=matrices["Lg_h"],
        Lf2_h=matrices.get("Lf2_h"),
        Lg_Lf_h=matrices.get("Lg_Lf_h"),
        decoupling=matrices["decoupling"],
        drift=matrices["drift"],
    )
