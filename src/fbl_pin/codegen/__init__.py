"""C code generation for embedded control loops, and compiled laws loaded back into Python.

Any registered law with a CasADi form (computed torque, feedback linearization in joint or
task space, a neural network's export; see :data:`fbl_pin.controllers.LAWS`) becomes one
self-contained C99 source and header (:func:`export_law`, or :func:`generate_c` for any
CasADi Function), compiled by the system compiler and usable again as a controller
(:func:`compile_function`). ``example_main.c`` (see :func:`write_example`) shows an embedded
engineer how to call a generated law at a fixed rate.

``precision="single"`` generates the law in ``float`` (for an FPU such as the
Cortex-M4F's); :mod:`.accuracy` bounds its error against the double law, and
:mod:`.embedded` builds it for aarch64 Linux and a bare-metal Cortex-M4F and reports its
flash, RAM, stack and operation count.
"""

from ..toolchain import (
    STRICT_FLAGS,
    CSource,
    build_library,
    cache_folder,
    compile_c,
    compile_function,
    find_compiler,
    generate_c,
    generate_c_library,
)
from ..toolchain.c_source import PRECISIONS
from .laws import (
    CONFIGURATIONS,
    LAWS,
    GeneratedLaw,
    default_name,
    example_template,
    export_law,
    generate_law,
    law_controller,
    law_function,
    pinocchio_configuration_port,
    write_example,
)

__all__ = [
    "CONFIGURATIONS",
    "LAWS",
    "PRECISIONS",
    "STRICT_FLAGS",
    "CSource",
    "GeneratedLaw",
    "build_library",
    "cache_folder",
    "compile_c",
    "compile_function",
    "default_name",
    "example_template",
    "export_law",
    "find_compiler",
    "generate_c",
    "generate_c_library",
    "generate_law",
    "law_controller",
    "law_function",
    "pinocchio_configuration_port",
    "write_example",
]
