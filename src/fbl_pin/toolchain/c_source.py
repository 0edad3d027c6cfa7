"""C99 source and header for a CasADi Function, ready for an embedded control loop.

CasADi's code generator writes the evaluation (no dynamic allocation; work arrays are
passed in and their sizes are macros in the header). fbl_pin adds what an embedded
engineer needs on top: a header comment documenting every port, a convenience entry point
``<name>_eval(in1, in2, ..., out1, ...)`` with stack work arrays, and code that compiles
cleanly with ``-std=c99 -Wall -Wextra -Werror -pedantic``.

Names and text come from untrusted files (URDF robot, joint and frame names, paths):
every symbol is a checked C identifier (:func:`~.identifiers.check_c_identifier`, which
also refuses symbols that collide with C, CasADi or each other) and every other text
reaching the header (descriptions, port notes) goes through
:func:`~.identifiers.c_comment_text`, so it cannot close the documentation comment.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca

from .._files import output_folder
from ..exceptions import InvalidArgument
from .identifiers import c_comment_text, check_c_identifier, check_no_collisions

#: Floating-point precisions of the generated C (``casadi_real``): C type per name.
PRECISIONS: dict[str, str] = {"double": "double", "single": "float"}
#: Largest finite ``float`` (FLT_MAX) and the smallest positive subnormal one.
FLT_MAX = 3.4028234663852886e38
FLT_TRUE_MIN = 1.401298464324817e-45

# libm functions CasADi's code may call; in single precision each becomes its f variant.
_LIBM = (
    "acos|acosh|asin|asinh|atan|atan2|atanh|cbrt|ceil|copysign|cos|cosh|erf|erfc|exp|exp2|"
    "expm1|fabs|fdim|floor|fma|fmax|fmin|fmod|hypot|log|log10|log1p|log2|pow|round|sin|"
    "sinh|sqrt|tan|tanh|trunc"
)
_LIBM_CALL = re.compile(rf"(?<![\w.])({_LIBM})(?=\s*\()")
# A floating literal as CasADi prints it (1.5000000000000000e+00, 0., 1e-10, 2.5).
_FLOAT_LITERAL = re.compile(
    r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])"
)


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`PRECISIONS` (``"double"``, ``"single"``).

    Raises
    ------
    InvalidArgument
        For any other value.
    """
    if not isinstance(precision, str) or precision not in PRECISIONS:
        raise InvalidArgument(f"precision must be one of {sorted(PRECISIONS)}; got {precision!r}")
    return precision


# A C function definition line as CasADi writes it: "<type> name(<params>) {" on one line.
_DEFINITION = re.compile(
    r"^(?:static )?(?:const )?[A-Za-z_][\w ]*?[\w*]\s*\**\b(\w+)\(([^()]*)\)\s*\{$", re.MULTILINE
)


@dataclass(frozen=True)
class CSource:
    """A generated C source and its header.

    Attributes
    ----------
    name : str
        C identifier of the function (prefix of every symbol).
    source, header : str
        Contents of ``<name>.c`` and ``<name>.h``.
    """

    name: str
    source: str
    header: str

    def write(self, folder: str | Path) -> tuple[Path, Path]:
        """Write ``<name>.c`` and ``<name>.h`` into ``folder``; return their paths."""
        folder = output_folder(folder)
        source, header = folder / f"{self.name}.c", folder / f"{self.name}.h"
        source.write_text(self.source)
        header.write_text(self.header)
        return source, header


def generate_c(
    function: ca.Function,
    name: str | None = None,
    *,
    description: Sequence[str] = (),
    port_notes: Mapping[str, str] | None = None,
    precision: str = "double",
) -> CSource:
    """Generate self-contained C99 code (needs only libm) for ``function``.

    Parameters
    ----------
    function : casadi.Function
        SX or MX function with dense inputs and outputs and named ports.
    name : str, optional
        C identifier; the function's name by default.
    description : sequence of str
        Lines put at the top of the header's documentation comment (what the law is); any
        text, escaped with :func:`~.identifiers.c_comment_text`.
    port_notes : mapping of str to str, optional
        A short note per port name (meaning, units), shown beside its size (escaped too).
    precision : {"double", "single"}
        ``casadi_real`` is ``double``, or ``float`` with the ``f`` variants of libm and
        ``float`` literals (no double arithmetic left: the code compiles with
        ``-Wdouble-promotion -Werror``).

    Raises
    ------
    InvalidArgument
        If ``name`` or a port name is not a valid C identifier, or is reserved (see
        :func:`~.identifiers.check_c_identifier`), ``precision`` is not one of
        :data:`PRECISIONS`, or in single precision a constant of the function is not a
        finite ``float`` (its magnitude exceeds FLT_MAX, or a nonzero one rounds to 0).
    """
    name = name or function.name()
    if isinstance(description, str):
        description = [description]
    return generate_c_library(
        name,
        [(name, function)],
        description=description,
        port_notes=port_notes,
        precision=precision,
    )


def generate_c_library(
    name: str,
    functions: Sequence[tuple[str, ca.Function]],
    *,
    description: Sequence[str] = (),
    port_notes: Mapping[str, str] | None = None,
    extra_source: str = "",
    extra_header: str = "",
    precision: str = "double",
) -> CSource:
    """One C99 file (and header) holding several functions, each with its ``_eval`` entry.

    Parameters
    ----------
    name : str
        C identifier of the file (``<name>.c``, ``<name>.h``).
    functions : sequence of (str, casadi.Function)
        C identifier and function; every symbol of a function starts with its identifier.
    description : sequence of str
        Lines at the top of the header's documentation comment; any text, escaped with
        :func:`~.identifiers.c_comment_text`.
    port_notes : mapping of str to str, optional
        A short note per port name, shown beside its size (escaped too).
    extra_source, extra_header : str
        C code appended to the source and declarations appended to the header (inside
        its ``extern "C"`` block), e.g. a loop calling the functions. Code, not text: the
        caller writes it from checked identifiers and numbers only.
    precision : {"double", "single"}
        Type of ``casadi_real`` (see :func:`generate_c`).

    Raises
    ------
    InvalidArgument
        If a name or a port name is not a valid C identifier or is reserved, two
        functions share one, or their generated symbols collide (see
        :func:`~.identifiers.check_no_collisions`); if ``precision`` is unknown or a
        constant does not fit a ``float`` in single precision.
    """
    import tempfile

    check_precision(precision)
    if isinstance(description, str):
        description = [description]
    identifiers = [name, *(identifier for identifier, _ in functions)]
    for identifier in identifiers:
        check_c_identifier(identifier)
    if len({identifier for identifier, _ in functions}) != len(functions):
        raise InvalidArgument(f"function names must differ; got {identifiers[1:]}")
    ports = {
        identifier: [*function.name_in(), *function.name_out()]
        for identifier, function in functions
    }
    for identifier, names in ports.items():
        for port in names:
            check_c_identifier(port, f"port name of {identifier!r}")
        if len(set(names)) != len(names):
            raise InvalidArgument(
                f"the ports of {identifier!r} must have distinct names; got {names}"
            )
    check_no_collisions(name, ports.items(), "function name")
    renamed = [
        function if function.name() == identifier else _renamed(function, identifier)
        for identifier, function in functions
    ]
    options: dict[str, Any] = {
        "with_header": True,
        "casadi_real": PRECISIONS[precision],
        "casadi_int": "long long int",
        "verbose": False,
    }
    with tempfile.TemporaryDirectory() as folder:
        generator = ca.CodeGenerator(f"{name}.c", options)
        for function in renamed:
            generator.add(function)
        generator.generate(folder + "/")
        source = (Path(folder) / f"{name}.c").read_text()
        header = (Path(folder) / f"{name}.h").read_text()
    source = _mark_parameters_used(source)
    if precision == "single":
        source = _single_precision(source, name)
    source += "".join(_convenience_entry(function, function.name()) for function in renamed)
    prototypes = "".join(_prototype(function, function.name()) for function in renamed)
    documentation = "\n".join(
        _documentation(
            function,
            function.name(),
            description if i == 0 else (),
            port_notes,
            precision=precision,
        )
        for i, function in enumerate(renamed)
    )
    header = documentation + _add_declarations(header, prototypes + extra_header)
    return CSource(name, source + extra_source, header)


def _renamed(function: ca.Function, name: str) -> ca.Function:
    inputs: Any = function.sx_in() if function.is_a("SXFunction") else function.mx_in()
    return ca.Function(name, inputs, function.call(inputs), function.name_in(), function.name_out())


def _mark_parameters_used(source: str) -> str:
    """Add ``(void)p;`` for each parameter: CasADi leaves some unused (-Wunused-parameter)."""

    def mark(match: re.Match[str]) -> str:
        parameters = [p.strip() for p in match.group(2).split(",")]
        names = [re.findall(r"(\w+)\s*$", p)[0] for p in parameters if p and p != "void"]
        return match.group(0) + "".join(f"\n  (void){parameter};" for parameter in names)

    return _DEFINITION.sub(mark, source)


def _ports(function: ca.Function) -> tuple[list[str], list[str]]:
    return list(function.name_in()), list(function.name_out())


def _convenience_entry(function: ca.Function, name: str) -> str:
    inputs, outputs = _ports(function)
    parameters = [f"const casadi_real* {port}" for port in inputs]
    parameters += [f"casadi_real* {port}" for port in outputs]
    lines = [
        "",
        "/* Convenience entry point: named ports, work arrays on the stack, no allocation. */",
        f"int {name}_eval({', '.join(parameters)}) {{",
        f"  const casadi_real* arg[{function.sz_arg()}];",
        f"  casadi_real* res[{function.sz_res()}];",
        f"  casadi_int iw[{function.sz_iw() + 1}];",
        f"  casadi_real w[{function.sz_w() + 1}];",
    ]
    lines += [f"  arg[{i}] = {port};" for i, port in enumerate(inputs)]
    lines += [f"  res[{i}] = {port};" for i, port in enumerate(outputs)]
    lines += [f"  return {name}(arg, res, iw, w, 0);", "}", ""]
    return "\n".join(lines)


def _prototype(function: ca.Function, name: str) -> str:
    inputs, outputs = _ports(function)
    parameters = [f"const casadi_real* {port}" for port in inputs]
    parameters += [f"casadi_real* {port}" for port in outputs]
    return f"int {name}_eval({', '.join(parameters)});\n"


def _add_declarations(header: str, declarations: str) -> str:
    marker = '#ifdef __cplusplus\n} /* extern "C" */'
    if marker not in header:
        return header + declarations
    return header.replace(marker, declarations + marker)


def _documentation(
    function: ca.Function,
    name: str,
    description: Sequence[str] = (),
    port_notes: Mapping[str, str] | None = None,
    *,
    precision: str = "double",
) -> str:
    """The header's documentation comment; every text in it is escaped (c_comment_text)."""
    notes = port_notes or {}
    real = PRECISIONS[precision]
    text = c_comment_text

    def describe(port: str, rows: int, columns: int) -> str:
        shape = f"{rows}" if columns == 1 else f"{rows} x {columns}, column-major"
        line = f" *   {text(port):<12} {real}[{rows * columns}]  ({shape})"
        return f"{line}  {text(notes[port])}" if port in notes else line

    inputs = [
        describe(p, function.size1_in(i), function.size2_in(i))
        for i, p in enumerate(function.name_in())
    ]
    outputs = [
        describe(p, function.size1_out(i), function.size2_out(i))
        for i, p in enumerate(function.name_out())
    ]
    about = [f" * {text(line)}".rstrip() for line in description]
    name, origin = text(name), text(function.name())
    return (
        "\n".join(
            [
                f"/* {name}: generated by fbl_pin from the CasADi Function '{origin}'.",
                *([" *", *about] if about else []),
                " *",
                f" * Call {name}_eval(inputs..., outputs...) with arrays of these sizes:",
                " * inputs",
                *inputs,
                " * outputs",
                *outputs,
                " *",
                f" * Or the raw CasADi API: {name}(arg, res, iw, w, 0) with work arrays of",
                f" * {name}_SZ_ARG, {name}_SZ_RES, {name}_SZ_IW and {name}_SZ_W entries"
                " (macros below).",
                f" * Precision: {precision} (casadi_real is {real}).",
                *_cost(function),
                " * No dynamic allocation; depends on libm only; returns 0 on success.",
                " * Non-finite input (NaN, inf) is not checked: the call still returns 0 and",
                " * the outputs are then NaN or inf; check them with isfinite() before use.",
                " * Reentrant: no static mutable state; each caller passes its own arrays.",
                " */",
                "",
            ]
        )
        + "\n"
    )


_NOT_FLOPS = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN, ca.OP_PARAMETER}


def flop_count(function: ca.Function) -> int:
    """Floating-point operations of one evaluation of an SX Function.

    Its instructions minus inputs, outputs, constants and copies.
    """
    return sum(
        1 for k in range(function.n_instructions()) if function.instruction_id(k) not in _NOT_FLOPS
    )


def _cost(function: ca.Function) -> list[str]:
    """Header lines: work-array sizes and operation count of one call."""
    lines = [
        f" * Work arrays: sz_arg {function.sz_arg()}, sz_res {function.sz_res()}, sz_iw "
        f"{function.sz_iw()}, sz_w {function.sz_w()} entries (on {function.name()}_eval's stack)."
    ]
    if function.is_a("SXFunction"):
        lines.append(
            f" * Cost: {flop_count(function)} floating-point operations "
            f"({function.n_instructions()} CasADi instructions) per call."
        )
    return lines


def _single_precision(source: str, name: str) -> str:
    """``source`` with float literals and the ``f`` libm functions (no double arithmetic).

    Only the code after CasADi's preamble (its macros and comments) is rewritten; every
    literal must be a finite ``float`` that keeps a nonzero value nonzero.

    Raises
    ------
    InvalidArgument
        If a constant overflows ``float`` (magnitude above FLT_MAX) or underflows to 0.
    """
    start = source.find("#define casadi_real")
    head, body = (source[:start], source[start:]) if start >= 0 else ("", source)

    def literal(match: re.Match[str]) -> str:
        text = match.group(1)
        value = abs(float(text))
        if not math.isfinite(value) or value > FLT_MAX:
            raise InvalidArgument(
                f"{name!r} cannot be generated in single precision: its constant {text} "
                f"overflows float (FLT_MAX = {FLT_MAX:.7g}); use precision='double', or "
                "rescale the model (e.g. a network's input or output scaling)"
            )
        if 0.0 < value < FLT_TRUE_MIN / 2:
            raise InvalidArgument(
                f"{name!r} cannot be generated in single precision: its constant {text} "
                "underflows to 0 in float; use precision='double'"
            )
        return text + "f"

    body = _FLOAT_LITERAL.sub(literal, body)
    body = _LIBM_CALL.sub(lambda match: match.group(1) + "f", body)
    return head + body
