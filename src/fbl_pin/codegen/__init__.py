"""C code generation for embedded control loops, and compiled laws loaded back into Python.

Any law with a CasADi Function (computed torque, feedback linearization in joint or task
space, a neural network's export) becomes one self-contained C99 source and header
(:func:`generate_c`), compiled by the system compiler and usable again as a controller
(:func:`compile_function`, :meth:`fbl_pin.controllers.SymbolicLaw.compiled`).
"""

from .build import STRICT_FLAGS, cache_folder, compile_c, compile_function, find_compiler
from .c_source import CSource, generate_c

__all__ = [
    "STRICT_FLAGS",
    "CSource",
    "cache_folder",
    "compile_c",
    "compile_function",
    "find_compiler",
    "generate_c",
]
