"""Start-up: lazy public names, a CLI that imports only its sub-command, caches found cold.

Imports are checked in fresh interpreters (``sys.modules`` of a subprocess), since this
test process has imported everything already. The compiled loop's cache is checked across
processes: both run with compilers on ``PATH`` that record every call (and in the second
process fail), so a single compiler start (even ``--version``) is seen.
"""

from __future__ import annotations

import ast
import importlib
import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import fbl_pin
from fbl_pin import cli, controllers, sim, toolchain
from fbl_pin.symbolic import build_kernel
from fbl_pin.symbolic import kernel_build as kb
from fbl_pin.toolchain import build as toolchain_build
from fbl_pin.toolchain.c_source import generate_c_library

SOURCE = Path(fbl_pin.__file__).resolve().parent
#: Modules a default run must not import: each costs 0.1-1 s of start-up.
HEAVY = ("matplotlib", "mujoco", "dask", "distributed", "meshcat", "pyarrow", "scipy", "tqdm")


def _fresh(code: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a new interpreter with this checkout first on the path."""
    environment = dict(os.environ if env is None else env)
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(SOURCE.parent), *filter(None, [environment.get("PYTHONPATH")])]
    )
    return subprocess.run(
        [sys.executable, "-c", code], env=environment, capture_output=True, text=True, timeout=600
    )


def _loaded_heavy(prelude: str, env: dict[str, str] | None = None) -> list[str]:
    heavy = f"','.join(m for m in {HEAVY!r} if m in sys.modules)"
    code = f"import sys\n{prelude}\nprint('loaded:' + {heavy})"
    run = _fresh(code, env)
    assert run.returncode == 0, run.stderr
    loaded = run.stdout.strip().splitlines()[-1].removeprefix("loaded:")
    return [name for name in loaded.split(",") if name]


# -- lazy public names ---------------------------------------------------------------------
def test_import_fbl_pin_loads_no_sub_module_and_nothing_heavy() -> None:
    run = _fresh(
        "import sys\nimport fbl_pin\n"
        "print(sorted(m for m in sys.modules if m.startswith('fbl_pin.')))\n"
        f"print([m for m in {HEAVY!r} + ('pinocchio', 'casadi') if m in sys.modules])"
    )
    assert run.returncode == 0, run.stderr
    submodules, heavy = run.stdout.strip().splitlines()
    assert submodules == "['fbl_pin._lazy']"  # the lazy loader only
    assert heavy == "[]"


def test_a_name_imports_only_what_it_needs() -> None:
    # The numeric loop and its plant, without the compiled loop, MuJoCo or the neural laws.
    assert _loaded_heavy("from fbl_pin import simulate, Quintic, load_robot") == []
    # A robot needs Pinocchio, not CasADi (which the symbolic laws load).
    run = _fresh("import sys\nfrom fbl_pin import load_robot\nprint('casadi' in sys.modules)")
    assert run.stdout.strip() == "False", run.stderr
    assert _loaded_heavy("from fbl_pin import MuJoCoPlant") == ["mujoco"]  # the check can fail


def _package_names(module: object) -> tuple[list[str], dict[str, str], dict[str, str]]:
    """``__all__``, the lazy table and the ``TYPE_CHECKING`` imports of a package."""
    path = Path(module.__file__)  # type: ignore[attr-defined]
    tree = ast.parse(path.read_text())
    typed: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for statement in node.body:
                assert isinstance(statement, ast.ImportFrom) and statement.level == 1
                for alias in statement.names:
                    typed[alias.asname or alias.name] = statement.module or ""
    return list(module.__all__), dict(module._PUBLIC), typed  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "package", [fbl_pin, controllers, sim, toolchain], ids=lambda m: m.__name__
)
def test_every_public_name_is_listed_three_times_alike_and_resolves(package: object) -> None:
    public, table, typed = _package_names(package)
    assert sorted(public) == sorted(table), "each name of __all__ needs one _PUBLIC entry"
    assert table == typed, "each _PUBLIC entry needs its import under TYPE_CHECKING"
    assert set(public) <= set(dir(package))
    for name in public:
        value = getattr(package, name)
        module = importlib.import_module(f"{package.__name__}.{table[name]}")  # type: ignore[attr-defined]
        assert value is getattr(module, name), name


def test_from_import_and_unknown_names() -> None:
    from fbl_pin import Robot, __version__, simulate  # noqa: F401 (what users write)

    assert Robot.__module__ == "fbl_pin.robot"
    assert isinstance(__version__, str) and __version__
    with pytest.raises(AttributeError, match="no attribute 'simulatee'"):
        fbl_pin.simulatee  # noqa: B018
    assert not hasattr(sim, "no_such_name")
    # Sub-modules are attributes, as with an eager package.
    run = _fresh("import fbl_pin\nprint(fbl_pin.sim.loop.simulate.__module__)")
    assert run.returncode == 0 and run.stdout.strip() == "fbl_pin.sim.loop", run.stderr
    with pytest.raises(ImportError):
        exec("from fbl_pin import no_such_name", {})


# -- the command line -------------------------------------------------------------------------
def test_the_parser_lists_every_command_in_order() -> None:
    parser = cli.build_parser()
    assert list(cli._sub_commands(parser)) == list(cli.COMMANDS)
    only = cli.build_parser(["simulate"])
    assert list(cli._sub_commands(only)) == ["simulate"]


def test_importing_the_command_line_loads_no_numpy_and_no_sub_command() -> None:
    run = _fresh(
        "import sys\nimport fbl_pin.cli\n"
        "print(sorted(m for m in sys.modules if m.startswith('fbl_pin.')), 'numpy' in sys.modules)"
    )
    assert run.stdout.strip() == "['fbl_pin._lazy', 'fbl_pin.cli'] False", run.stderr


def test_the_program_pauses_the_collector_and_a_caller_keeps_it_untouched() -> None:
    # As the program (python -m fbl_pin.cli), main pauses the collector while importing
    # and freezes what exists; called with arguments it changes nothing. Both print the
    # same run to the last digit: the collector decides no number.
    argv = ["simulate", "--duration", "0.2"]
    program = subprocess.run(
        [sys.executable, "-m", "fbl_pin.cli", *argv],
        env=dict(os.environ, PYTHONPATH=str(SOURCE.parent)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert program.returncode == 0, program.stderr
    called = _fresh(
        "import gc\nfrom fbl_pin.cli import main\n"
        f"assert main({argv!r}) == 0\n"
        "assert gc.isenabled() and gc.get_freeze_count() == 0, gc.get_freeze_count()\n"
    )
    assert called.returncode == 0, called.stderr
    assert called.stdout == program.stdout


def test_main_as_the_program_leaves_the_collector_on_with_the_start_frozen() -> None:
    # main() without argv is the program (sys.argv): after it the collector runs again and
    # what the imports made stays frozen; with argv given, nothing is frozen.
    state = "print(gc.isenabled(), gc.get_freeze_count() > 0, gc.get_freeze_count() == 0)"
    program = _fresh(
        "import gc, sys\nfrom fbl_pin.cli import main\n"
        "sys.argv = ['fbl-pin', 'robots']\nassert main() == 0\n" + state
    )
    assert program.returncode == 0, program.stderr
    assert program.stdout.splitlines()[-1] == "True True False"
    caller = _fresh(
        "import gc\nfrom fbl_pin.cli import main\nassert main(['robots']) == 0\n" + state
    )
    assert caller.returncode == 0, caller.stderr
    assert caller.stdout.splitlines()[-1] == "True False True"
    assert caller.stdout == program.stdout.replace("True True False", "True False True")


def test_simulate_imports_only_its_own_command_and_nothing_heavy(tmp_path: Path) -> None:
    prelude = (
        "from fbl_pin.cli import main\n"
        "assert main(['simulate', '--duration', '0.05']) == 0\n"
        "assert not [m for m in sys.modules if m.startswith('fbl_pin.cli.')"
        " and m not in ('fbl_pin.cli.simulate', 'fbl_pin.cli.arguments')], sys.modules\n"
        "assert 'fbl_pin.sim.compiled_loop' not in sys.modules\n"
    )
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    # The first run validates two_link's URDF with yourdfpy (trimesh, SciPy); the second
    # finds its verdict in the cache and imports none of it.
    assert "scipy" in _loaded_heavy(prelude, env)
    assert list((tmp_path / "xdg" / "fbl_pin" / "urdf-valid").iterdir())
    assert _loaded_heavy(prelude, env) == []


def test_a_changed_urdf_is_validated_again(tmp_path: Path, monkeypatch) -> None:
    from fbl_pin import load_urdf

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    verdicts = tmp_path / "xdg" / "fbl_pin" / "urdf-valid"
    copy = tmp_path / "arm.urdf"
    copy.write_text((SOURCE / "urdf" / "two_link.urdf").read_text())
    load_urdf(copy)
    load_urdf(copy)
    assert len(list(verdicts.iterdir())) == 1  # one text, one verdict
    copy.write_text(copy.read_text() + "<!-- edited -->\n")
    load_urdf(copy)
    assert len(list(verdicts.iterdir())) == 2  # other bytes: validated (and recorded) anew


# -- caches found without a compiler -------------------------------------------------------------
#: Records its call, then fails if $FBL_TEST_COMPILERS_FAIL is set, else runs the real one
#: (a cached library is keyed by its compiler, so both processes must see the same one).
RECORDING_COMPILER = """#!/bin/sh
echo "$0 $*" >> "{log}"
[ -n "$FBL_TEST_COMPILERS_FAIL" ] && exit 1
exec {real} "$@"
"""


def _compilers_that_record(folder: Path, log: Path) -> str:
    folder.mkdir()
    for name in ("cc", "gcc", "clang", "c++", "g++", "clang++"):
        script = folder / name
        real = shlex.quote(shutil.which(name) or "false")
        script.write_text(RECORDING_COMPILER.format(log=log, real=real))
        script.chmod(0o755)
    return str(folder)


@pytest.fixture
def private_cache(tmp_path: Path) -> Path:
    """An empty cache holding a copy of the session's kernel only (``XDG_CACHE_HOME``)."""
    entry = build_kernel().parent
    root = tmp_path / "xdg"
    shutil.copytree(entry, root / "fbl_pin" / "kernel" / entry.name)
    (root / "fbl_pin" / "kernel" / entry.name / kb._VERIFIED).unlink(missing_ok=True)
    return root


@pytest.mark.kernel
def test_the_compiled_loop_is_reused_by_a_second_process_without_a_compiler(
    private_cache: Path, tmp_path: Path
) -> None:
    env = {key: value for key, value in os.environ.items() if key not in ("CC", "CXX")}
    env["XDG_CACHE_HOME"] = str(private_cache)
    log = tmp_path / "compiler-calls.log"
    env["PATH"] = os.pathsep.join([_compilers_that_record(tmp_path / "bin", log), env["PATH"]])
    command = "from fbl_pin.cli import main\nraise SystemExit(main({argv!r}))"
    argv = ["simulate", "--engine", "compiled", "--duration", "0.5"]
    first = _fresh(command.format(argv=argv), env)
    assert first.returncode == 0, first.stderr
    libraries = list((private_cache / "fbl_pin" / "codegen").rglob("*.so"))
    assert len(libraries) == 1  # the first process generated and compiled the loop
    compiled = log.read_text()

    env["FBL_TEST_COMPILERS_FAIL"] = "1"
    second = _fresh(command.format(argv=argv), env)
    assert second.returncode == 0, second.stderr
    assert log.read_text() == compiled  # not one compiler start, not even --version
    assert second.stdout == first.stdout  # the same metrics, to the last printed digit
    # The recording compilers do catch a process that needs one: another law's loop.
    third = _fresh(command.format(argv=[*argv, "--controller", "pd"]), env)
    assert third.returncode == 2 and "compiler" in third.stderr
    assert log.read_text() != compiled


def test_cached_library_is_found_by_what_the_c_is_generated_from(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    x = ca.SX.sym("x", 2)
    function = ca.Function("twice", [x], [2 * x], ["x"], ["y"])
    calls: list[int] = []

    def generate() -> object:
        calls.append(1)
        return generate_c_library("fbl_test_twice", [("fbl_test_twice_f", function)])

    identity = ["fbl_test_twice", function.serialize()]
    library = toolchain_build.cached_library(identity, generate)  # type: ignore[arg-type]
    assert calls == [1]
    assert toolchain_build.cached_library(identity, generate) == library  # type: ignore[arg-type]
    assert calls == [1]  # found: no C generated again
    # A damaged library is not loaded but rebuilt from freshly generated C.
    library.write_bytes(b"garbage")
    assert toolchain_build.cached_library(identity, generate) == library  # type: ignore[arg-type]
    assert calls == [1, 1]
    # An index entry pointing outside the cache is ignored.
    (index,) = (tmp_path / "xdg" / "fbl_pin" / "codegen" / "index").iterdir()
    index.write_text(json.dumps({"library": str(tmp_path / "elsewhere.so")}))
    assert toolchain_build.cached_library(identity, generate) == library  # type: ignore[arg-type]
    assert calls == [1, 1, 1]
    # Loaded only now: overwriting a loaded library in place would crash this process.
    loaded = ca.external("fbl_test_twice_f", str(library))
    assert np.allclose(np.asarray(loaded(np.array([1.5, -2.0]))).ravel(), [3.0, -4.0])
    # Other Functions, another library.
    other = ca.Function("twice", [x], [3 * x], ["x"], ["y"])
    assert (
        toolchain_build.cached_library(
            ["fbl_test_twice", other.serialize()],
            lambda: generate_c_library("fbl_test_twice", [("fbl_test_twice_f", other)]),
        )
        != library
    )


@pytest.mark.kernel
def test_a_verified_kernel_is_not_hashed_again_until_it_changes(private_cache: Path) -> None:
    (entry,) = (private_cache / "fbl_pin" / "kernel").iterdir()
    executable = entry / kb._EXECUTABLE
    hashed: list[Path] = []
    original = kb.fingerprint_mismatch

    def counting(path: Path, recorded: dict) -> str | None:
        hashed.append(path)
        return original(path, recorded)

    kb.fingerprint_mismatch = counting  # type: ignore[assignment]
    try:
        assert kb.entry_mismatch(entry) is None
        assert kb.entry_mismatch(entry) is None
        assert hashed == [executable]  # the second check trusted the unchanged file
        with executable.open("r+b") as stream:  # same size, other bytes
            stream.seek(executable.stat().st_size // 2)
            stream.write(b"\0" * 64)
        assert "SHA-256" in (kb.entry_mismatch(entry) or "")
        assert hashed == [executable, executable]
    finally:
        kb.fingerprint_mismatch = original  # type: ignore[assignment]


# -- what a kernel build costs, per unit ---------------------------------------------------------
def test_reaping_a_unit_reports_its_cpu_time_and_peak_memory() -> None:
    # A child that holds 200 MB and spins for a while: its own rusage, not this process's.
    code = "b = bytearray(200_000_000)\nfor i in range(3_000_000): pass\n"
    process = subprocess.Popen([sys.executable, "-c", code])
    while (reaped := kb._reap(process)) is None:
        pass
    status, cpu, peak = reaped
    assert status == 0 and process.returncode == 0
    assert peak > 200e6  # the buffer is resident (bytearray zero-fills it)
    assert cpu > 0.0  # the loop spun in the child: its own CPU time is reported
