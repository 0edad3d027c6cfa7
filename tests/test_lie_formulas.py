"""The Lie derivatives as formulas: CasADi SX -> SymPy, proved equal to thesis eq. 4.56-4.61.

The thesis's closed form (its eq. 4.44-4.45 dynamics, 4.56-4.61 Lie derivatives, 4.29 law)
is written out here as the test oracle only. Our formulas come from Pinocchio on CasADi
symbols, with the masses m_1, m_2 as symbols and the URDF's l1 = 1 m, l2 = 1.5 m,
g = 9.81 m/s² as exact fractions. "Equal" means the simplified difference is exactly the
number 0: simplify_trig reduces the difference's numerator modulo sin² + cos² = 1, which
gives 0 only for an identity (no tolerance, no sampled states).
"""

from __future__ import annotations

import sys
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from conftest import L1, L2, M1, M2, G
from fbl_pin import (
    ControlAffineSystem,
    FeedbackLinearization,
    InvalidArgument,
    MissingDependency,
    OutputLinearization,
)
from fbl_pin.formulas import (
    casadi_to_sympy,
    exact_constant,
    group_terms,
    lie_formulas,
    mass_parameters,
    simplify_trig,
    sx_to_sympy,
)


def exact(value: float):
    return sp.Rational(Fraction(str(value)))


@pytest.fixture(scope="module")
def formulas(two_link):
    system = ControlAffineSystem.from_robot(two_link)
    return lie_formulas(OutputLinearization.of(system, system.joint_output()))


@pytest.fixture(scope="module")
def thesis(formulas):
    """Thesis eq. 4.56-4.61, with the typos of 4.58 and 4.60 corrected, and the printed ones."""
    m1, m2 = formulas.masses
    q1, q2 = formulas.q
    dq1, dq2 = formulas.dq
    l1, l2, g = exact(L1), exact(L2), exact(G)
    c2 = sp.cos(q2)
    den = l1**2 * (-m1 - m2 + m2 * c2**2)  # the thesis's common denominator, −det M / (m2 l2²)
    a11 = l1**2 * m1 + l1**2 * m2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2  # M11 (eq. 4.46)
    c1_term = (  # C1 of eq. 4.48: Coriolis and gravity on joint 1
        -m2 * l1 * l2 * (2 * dq1 * dq2 + dq2**2) * sp.sin(q2)
        + (m1 + m2) * g * l1 * sp.cos(q1)
        + m2 * g * l2 * sp.cos(q1 + q2)
    )
    c2_term = m2 * l1 * l2 * dq1**2 * sp.sin(q2) + m2 * g * l2 * sp.cos(q1 + q2)  # C2, eq. 4.51
    printed_4_58 = sp.Matrix(
        [
            [1 / den, (l2 + l1 * c2) / (l2 * den)],
            [(-l2 + l1 * c2) / (l2 * den), a11 / (m2 * l2**2 * den)],
        ]
    )
    # Corrected: the diagonal entries take a minus sign, the (2,1) numerator is l2 + l1 cos q2
    # (then the matrix is symmetric, as M⁻¹ must be).
    corrected_4_58 = sp.Matrix(
        [
            [-1 / den, (l2 + l1 * c2) / (l2 * den)],
            [(l2 + l1 * c2) / (l2 * den), -a11 / (m2 * l2**2 * den)],
        ]
    )
    eq_4_59 = c1_term / den - (l2 + l1 * c2) * c2_term / (l2 * den)  # as printed: correct
    printed_4_60 = (-l2 + l1 * c2) / (l2 * den) * c1_term + a11 / (m2 * l2**2 * den) * c2_term
    corrected_4_60 = (-l2 - l1 * c2) / (l2 * den) * c1_term + a11 / (m2 * l2**2 * den) * c2_term
    return {
        "Lg_h": sp.zeros(2, 2),  # eq. 4.56
        "Lf_h": sp.Matrix([dq1, dq2]),  # eq. 4.57
        "printed_4_58": printed_4_58,
        "Lg_Lf_h": corrected_4_58,
        "printed_4_61": sp.Matrix([eq_4_59, printed_4_60]),
        "Lf2_h": sp.Matrix([eq_4_59, corrected_4_60]),  # eq. 4.61 stacks 4.59 and 4.60
    }


def is_zero(matrix) -> list[list[bool]]:
    simplified = simplify_trig(matrix)
    return [[simplified[i, j] == 0 for j in range(matrix.cols)] for i in range(matrix.rows)]


@pytest.mark.kernel
@pytest.mark.parametrize("name", ["Lg_h", "Lf_h", "Lg_Lf_h", "Lf2_h"])
def test_lie_derivatives_are_the_thesis_closed_form_exactly(formulas, thesis, name):
    difference = getattr(formulas, name) - thesis[name]
    assert simplify_trig(difference) == sp.zeros(*difference.shape)


@pytest.mark.kernel
def test_eq_4_58_and_4_60_as_printed_do_not_match(formulas, thesis):
    # The check can fail: the printed matrix differs from ours in exactly the three entries
    # whose sign is wrong; its (1,2) entry is right.
    assert is_zero(formulas.Lg_Lf_h - thesis["printed_4_58"]) == [[False, True], [False, False]]
    # eq. 4.60 inherits the (2,1) numerator −l2 + l1 cos q2; eq. 4.59 is right.
    assert is_zero(formulas.Lf2_h - thesis["printed_4_61"]) == [[True], [False]]


@pytest.mark.kernel
def test_mass_symbols_give_back_the_urdf_parameters(formulas, two_link):
    system = ControlAffineSystem.from_robot(two_link)
    assert [str(m) for m in formulas.masses] == ["m_1", "m_2"]
    values = formulas.params.subs(dict(zip(formulas.masses, [M1, M2], strict=True)))
    np.testing.assert_array_equal(np.array(values, dtype=float).ravel(), system.nominal_params)
    # the decoupling matrix and drift of y = q are L_g L_f h and L_f² h
    assert formulas.decoupling == formulas.Lg_Lf_h and formulas.drift == formulas.Lf2_h


@pytest.mark.kernel
def test_fl_law_is_the_thesis_law_exactly(formulas, thesis, two_link):
    # Thesis eq. 4.29/4.34: u = (L_g L_f h)⁻¹ (v − L_f² h), with the corrected 4.58 and 4.60.
    law = FeedbackLinearization(two_link, feedforward=False, compiled=False).law
    inverse = simplify_trig(thesis["Lg_Lf_h"].inv())  # = M of eq. 4.44-4.45
    v = sp.Matrix(sp.symbols("v_1:3", real=True))
    ours = formulas.law(law, simplify=False)
    assert simplify_trig(ours - inverse * (v - thesis["Lf2_h"])) == sp.zeros(2, 1)
    # ... and the printed 4.58 would give another law: its inverse, the gain on v, differs.
    wrong = simplify_trig(thesis["printed_4_58"].inv())
    assert simplify_trig(wrong - inverse) != sp.zeros(2, 2)
    # Every port symbolic: v = k_D ė + k_p e with e = r − q (eq. 4.40-4.42), as in eq. 4.43.
    r, dr, ddr, kp, kd = (
        sp.Matrix(sp.symbols(f"{s}_1:3", real=True)) for s in "r dr ddr kp kd".split()
    )
    ports = formulas.arguments() | {"y_d": r, "dy_d": dr, "ddy_d": ddr, "kp": kp, "kv": kd}
    tau = casadi_to_sympy(law, ports)["tau"]
    q, dq = sp.Matrix(formulas.q), sp.Matrix(formulas.dq)
    command = kd.multiply_elementwise(dr - dq) + kp.multiply_elementwise(r - q)
    assert simplify_trig(tau - inverse * (command - thesis["Lf2_h"])) == sp.zeros(2, 1)


def test_conversion_agrees_with_casadi_numerically():
    # Each supported operation once; the SymPy expression evaluated by mpmath equals
    # CasADi's double evaluation to a few ulps (1e-12 relative covers the chains below).
    x = ca.SX.sym("x", 3)
    expression = ca.vertcat(
        ca.sin(x[0]) * ca.cos(x[1]) / (1 + x[2] ** 2),
        ca.sqrt(ca.exp(x[0]) + 1) - ca.log(2 + x[1] ** 2) + ca.atan2(x[1], x[0]),
        ca.if_else(x[0] > x[1], ca.fmin(x[0], x[2]), ca.fmax(x[1], x[2]) * 2.5),
        ca.tanh(x[2]) + ca.fabs(x[1]) - 1 / (3 + x[0]) + ca.sinh(x[1]) * ca.cosh(x[2]),
        ca.tan(x[0] / 4) + ca.asin(x[1] / 5) + ca.acos(x[2] / 5) + ca.atan(x[0]),
        ca.constpow(x[0], 3) + ca.power(2 + x[1] ** 2, x[2]) - ca.sign(x[2]),
    )
    symbols = sp.symbols("x_0:3", real=True)
    formula = sx_to_sympy(expression, [(x, symbols)])
    evaluate = ca.Function("e", [x], [expression])
    rng = np.random.default_rng(3)
    for point in rng.uniform(-2.0, 2.0, (20, 3)):
        ours = np.array(formula.subs(dict(zip(symbols, point, strict=True))).evalf(30), float)
        np.testing.assert_allclose(ours.ravel(), np.asarray(evaluate(point)).ravel(), rtol=1e-12)


def test_constants_become_the_fractions_they_mean():
    assert exact_constant(9.81) == sp.Rational(981, 100)
    assert exact_constant(1.5 * 9.81) == sp.Rational(2943, 200)  # 14.715000000000002
    assert exact_constant(np.pi) == sp.Float(np.pi)  # no small fraction rounds to π
    assert exact_constant(float("inf")) == sp.oo


def test_mass_parameters_scale_each_body():
    masses, params = mass_parameters([2.0, 2.0, 0, 0, 0, 0, 2.0, 0, 0, 2.0] + [0.0] * 10)
    (m1,) = masses  # the massless second body gets no symbol
    assert list(params[:10]) == [m1, m1, 0, 0, 0, 0, m1, 0, 0, m1] and not any(params[10:])
    with pytest.raises(InvalidArgument, match="10 values per body; got 7"):
        mass_parameters([1.0] * 7)


def test_unsupported_operation_is_named():
    x = ca.SX.sym("x")
    with pytest.raises(InvalidArgument, match="OP_ERFINV, which has no SymPy translation"):
        sx_to_sympy(ca.erfinv(x) + 1, [(x, [sp.Symbol("x")])])


def test_bad_arguments_are_named():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    function = ca.Function("f", [x, y], [x * y], ["x", "y"], ["z"])
    with pytest.raises(InvalidArgument, match=r"missing \['y'\], unknown \['w'\]"):
        casadi_to_sympy(function, {"x": [1], "w": [2]})
    with pytest.raises(InvalidArgument, match="'y' has the wrong number of entries; expected 1"):
        casadi_to_sympy(function, {"x": [1], "y": [2, 3]})
    with pytest.raises(InvalidArgument, match="'y' must hold SymPy expressions or numbers"):
        casadi_to_sympy(function, {"x": [1], "y": [object()]})
    assert casadi_to_sympy(function, {"x": 3, "y": sp.Symbol("b")})["z"][0] == 3 * sp.Symbol("b")
    with pytest.raises(InvalidArgument, match="must be one of the purely symbolic arguments"):
        sx_to_sympy(x * y, [(x, [1])])
    with pytest.raises(InvalidArgument, match=r"function must be a casadi\.Function of SX"):
        a = ca.MX.sym("a")
        casadi_to_sympy(ca.Function("m", [a], [a * 2]), {"i0": [1]})
    with pytest.raises(InvalidArgument, match="must be an OutputLinearization; got str"):
        lie_formulas("q")


def test_missing_sympy_gives_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "sympy", None)  # import sympy now raises ImportError
    with pytest.raises(MissingDependency, match="pip install sympy") as caught:
        x = ca.SX.sym("x")
        sx_to_sympy(x * 2, [(x, [1])])
    assert isinstance(caught.value, ImportError)


@pytest.mark.kernel
def test_latex_groups_terms_without_changing_the_value(formulas):
    # The shown form of L_f² h(1) is one fraction over m_1 + m_2 sin² q_2 (the thesis's −D),
    # grouped by velocities, with sin q_1 sin q_2 − cos q_1 cos q_2 recombined.
    m1, m2 = formulas.masses
    fixed = set(formulas.q) | set(formulas.masses)
    shown = group_terms(formulas.Lf2_h[0], fixed)
    assert simplify_trig(shown - formulas.Lf2_h[0]) == 0
    assert sp.fraction(shown)[1] == 100 * (m1 + m2 * sp.sin(formulas.q[1]) ** 2)
    assert "sin{\\left(q_{1} + q_{2} \\right)}" in formulas.latex("Lf2_h")
    assert (
        formulas.latex("Lf_h")
        == r"L_f h = \left[\begin{matrix}\dot{q}_{1}\\\dot{q}_{2}\end{matrix}\right]"
    )
    with pytest.raises(InvalidArgument, match="name must be one of"):
        formulas.latex("Lf3_h")
