"""The kernel's Functions cached on disk, and a start-up that asks nothing it asked before.

A process that needs the symbolic Functions of a model the kernel has seen loads them from
the kernel's cache entry (``<entry>/functions/<model key>.casadi``) instead of starting the
kernel; the wheels that key the entry are read from their ``.dist-info`` folders instead of
through ``importlib.metadata``. Checked across real processes: every subprocess a child
starts from Python is recorded by a spy on ``subprocess.Popen`` (the kernel, its
``--version`` check, a compiler, ``uname``), and compilers on ``PATH`` that record their
calls (and fail, unless a process is to compile) catch any compiler started otherwise.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import casadi
import numpy as np
import pinocchio as pin
import pytest

import fbl_pin
from conftest import thesis_dynamics
from fbl_pin import load_robot
from fbl_pin.symbolic import build_kernel, symbolic_dynamics
from fbl_pin.symbolic import dynamics as symbolic_dynamics_module
from fbl_pin.symbolic import kernel_build as kb
from fbl_pin.symbolic import kernel_run as kr

SOURCE = Path(fbl_pin.__file__).resolve().parents[1]

#: Put before a child's code: records the argv of every subprocess it starts from Python
#: into $FBL_TEST_SPAWNS at exit (subprocess is imported lazily, so the class is patched).
SPY = """\
import atexit, json, os, subprocess
_started = []
_init = subprocess.Popen.__init__
def _spy(self, args, *rest, **options):
    _started.append([str(a) for a in args] if isinstance(args, (list, tuple)) else [str(args)])
    _init(self, args, *rest, **options)
subprocess.Popen.__init__ = _spy
atexit.register(lambda: open(os.environ["FBL_TEST_SPAWNS"], "w").write(json.dumps(_started)))
"""

#: The child's work: two_link's symbolic dynamics at fixed states, every number as hex.
DYNAMICS = """\
import json
import numpy as np
from fbl_pin import load_robot
from fbl_pin.symbolic import symbolic_dynamics
d = symbolic_dynamics(load_robot("two_link").model)
rng = np.random.default_rng(7)
values = []
for _ in range(5):
    q, v, a = rng.uniform(-np.pi, np.pi, (3, 2))
    for out in (d.rnea(q, v, a, d.params), d.crba(q, d.params), d.aba(q, v, a, d.params),
                d.minv(q, d.params), d.frame_positions(q)):
        values += [float(x).hex() for x in np.asarray(out, dtype=float).ravel()]
print(json.dumps(values))
"""

#: Records its call, then fails if $FBL_TEST_COMPILERS_FAIL is set, else runs the real one:
#: both processes of a test see the same compiler (a library is keyed by its compiler).
RECORDING_COMPILER = """#!/bin/sh
echo "$0 $*" >> "{log}"
[ -n "$FBL_TEST_COMPILERS_FAIL" ] && exit 1
exec {real} "$@"
"""


@pytest.fixture
def private_cache(tmp_path: Path) -> Path:
    """``XDG_CACHE_HOME`` holding a copy of the session's kernel only, without Functions."""
    entry = build_kernel().parent
    root = tmp_path / "xdg"
    copy = root / "fbl_pin" / "kernel" / entry.name
    shutil.copytree(entry, copy, ignore=shutil.ignore_patterns(kr.FUNCTIONS_FOLDER, kb._VERIFIED))
    return root


def _environment(cache: Path, tmp_path: Path) -> dict[str, str]:
    env = {key: value for key, value in os.environ.items() if key not in ("CC", "CXX")}
    env["XDG_CACHE_HOME"] = str(cache)
    env["FBL_TEST_SPAWNS"] = str(tmp_path / "spawns.json")
    env["FBL_TEST_COMPILERS_FAIL"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(SOURCE), *filter(None, [env.get("PYTHONPATH")])])
    folder = tmp_path / "bin"
    folder.mkdir(exist_ok=True)
    for name in ("cc", "gcc", "clang", "c++", "g++", "clang++"):
        script = folder / name
        real = shlex.quote(shutil.which(name, path=env["PATH"]) or "false")
        script.write_text(RECORDING_COMPILER.format(log=tmp_path / "compiler-calls.log", real=real))
        script.chmod(0o755)
    env["PATH"] = os.pathsep.join([str(folder), env["PATH"]])
    return env


def _child(code: str, env: dict[str, str]) -> tuple[str, list[list[str]]]:
    """Run ``code`` after the spy in a new interpreter: (its stdout, the subprocesses started)."""
    run = subprocess.run(
        [sys.executable, "-c", SPY + code], env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr
    return run.stdout, json.loads(Path(env["FBL_TEST_SPAWNS"]).read_text())


def _kernel_runs(started: list[list[str]]) -> list[list[str]]:
    """The kernel runs on a model among ``started``: ``fbl_pin_kernel <model> <output>``."""
    return [argv for argv in started if Path(argv[0]).name == kb._EXECUTABLE and len(argv) == 3]


def _function_files(cache: Path) -> list[Path]:
    return sorted((cache / "fbl_pin" / "kernel").glob(f"*/{kr.FUNCTIONS_FOLDER}/*.casadi"))


def _values(stdout: str) -> list[float]:
    return [float.fromhex(value) for value in json.loads(stdout.strip().splitlines()[-1])]


def _check_against_the_thesis(values: list[float]) -> None:
    # The Functions are two_link's own: its mass matrix at the states DYNAMICS drew equals
    # the thesis's closed form (eq. 4.6) to rounding of O(10) kg m^2 entries.
    rng = np.random.default_rng(7)
    per_state = len(values) // 5
    for index in range(5):
        q, v, a = rng.uniform(-np.pi, np.pi, (3, 2))
        mass, coriolis, gravity = thesis_dynamics(q, v)
        block = values[index * per_state : (index + 1) * per_state]
        np.testing.assert_allclose(block[:2], mass @ a + coriolis + gravity, atol=1e-10)
        np.testing.assert_allclose(np.reshape(block[2:6], (2, 2)), mass, atol=1e-12)


# -- the Functions cache, across processes -----------------------------------------------------
@pytest.mark.kernel
def test_a_second_process_loads_the_functions_without_the_kernel(
    private_cache: Path, tmp_path: Path
) -> None:
    env = _environment(private_cache, tmp_path)
    first, started = _child(DYNAMICS, env)
    assert len(_kernel_runs(started)) == 1  # the first process generated them
    (cached,) = _function_files(private_cache)  # and kept them, one file for the model
    written = cached.stat()
    _check_against_the_thesis(_values(first))

    second, started = _child(DYNAMICS, env)
    assert started == []  # no kernel, no --version check, no compiler: not one subprocess
    assert second == first  # every number to the last bit (hex floats)
    after = cached.stat()
    assert (after.st_ino, after.st_mtime_ns) == (written.st_ino, written.st_mtime_ns)
    assert not (tmp_path / "compiler-calls.log").exists()


@pytest.mark.kernel
@pytest.mark.parametrize(
    "damage",
    [
        "truncated",
        "one byte changed",
        "header only",
        "garbage",
        "the first key scheme",
        "no Functions",
        "another model's Functions",
    ],
)
def test_a_damaged_functions_file_is_regenerated(
    private_cache: Path, tmp_path: Path, damage: str
) -> None:
    env = _environment(private_cache, tmp_path)
    first, _ = _child(DYNAMICS, env)
    (cached,) = _function_files(private_cache)
    good = cached.read_bytes()
    header, _, payload = good.partition(b"\n")
    assert header == kr._header(payload)
    assert header.endswith(hashlib.sha256(kr._FORMAT + b"\n" + payload).hexdigest().encode())
    if damage == "truncated":
        cached.write_bytes(good[: len(good) // 2])
    elif damage == "one byte changed":  # same size: only the digest tells
        middle = len(header) + 1 + len(payload) // 2
        cached.write_bytes(good[:middle] + bytes([good[middle] ^ 1]) + good[middle + 1 :])
    elif damage == "header only":
        cached.write_bytes(header + b"\n")
    elif damage == "garbage":
        cached.write_bytes(b"not a casadi file at all\n\0\xff")
    elif damage == "the first key scheme":  # its header: the digest of the payload alone
        old = b"fbl_pin kernel functions sha256=" + hashlib.sha256(payload).hexdigest().encode()
        cached.write_bytes(old + b"\n" + payload)
    else:  # a valid digest over something else: no Functions, or another model's
        if damage == "no Functions":
            serializer = casadi.StringSerializer()
            serializer.pack([casadi.DM([1.0, 2.0]), casadi.DM(3.0)])
            other = serializer.encode().encode("ascii")
        else:
            other = kr._run(load_robot("ur5").model, build_kernel(), kb.find_toolchain())
        cached.write_bytes(kr._header(other) + b"\n" + other)
    second, started = _child(DYNAMICS, env)
    assert len(_kernel_runs(started)) == 1  # the damage was seen: generated again
    assert second == first  # the right Functions, bit for bit
    assert cached.read_bytes() == good  # and the file repaired


@pytest.mark.kernel
def test_a_second_simulate_process_starts_no_subprocess_at_all(
    private_cache: Path, tmp_path: Path
) -> None:
    # The whole default run: the compiled CTC law and plant step, the kernel's Functions.
    env = _environment(private_cache, tmp_path)
    code = "from fbl_pin.cli import main\nraise SystemExit(main(['simulate', '--duration', '0.5']))"
    env_first = {k: v for k, v in env.items() if k != "FBL_TEST_COMPILERS_FAIL"}  # compile
    first, started = _child(code, env_first)
    assert len(_kernel_runs(started)) == 1
    assert any(
        Path(argv[0]).name in ("cc", "gcc", "clang") for argv in started
    )  # the law was compiled
    compiled = (tmp_path / "compiler-calls.log").read_text()
    second, started = _child(code, env)  # the same compiler, failing if started
    assert started == []  # neither the kernel nor a compiler (not even --version) nor uname
    assert second == first  # the same metrics, to the last printed digit
    assert (tmp_path / "compiler-calls.log").read_text() == compiled


# -- one file per kinematic structure -------------------------------------------------------
@pytest.mark.kernel
def test_the_kernel_output_does_not_depend_on_the_inertias() -> None:
    # Why the model key zeroes the inertias: the kernel replaces them by the symbolic
    # params, so its output for UR5 with random inertias is the same file, byte for byte.
    # If a kernel change ever used the numeric inertias, this fails (and the key must change).
    model = load_robot("ur5").model
    other = model.copy()
    rng = np.random.default_rng(3)
    for index in range(1, other.njoints):
        other.inertias[index] = pin.Inertia(
            float(rng.uniform(0.1, 5.0)),
            rng.uniform(-0.1, 0.1, 3),
            np.diag(rng.uniform(1e-3, 1e-1, 3)),
        )
    executable, toolchain = build_kernel(), kb.find_toolchain()
    assert kr._run(model, executable, toolchain) == kr._run(other, executable, toolchain)
    assert kr.function_key(model) == kr.function_key(other)
    assert kr.model_binary(model) != kr.model_binary(other)  # the models do differ
    # Anything else in the model keys the Functions: another gravity, another file.
    lighter_gravity = model.copy()
    lighter_gravity.gravity.linear = np.array([0.0, 0.0, -1.62])
    assert kr.function_key(lighter_gravity) != kr.function_key(model)


@pytest.mark.kernel
def test_mass_variants_share_one_kernel_run(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(kr, "_generated", {})
    # and no SymbolicDynamics an earlier test of this process made from the older memo
    monkeypatch.setattr(symbolic_dynamics_module, "_cache", {})
    runs: list[str] = []
    original = kr._run

    def counting(model: pin.Model, executable: Path, toolchain: kb.Toolchain) -> bytes:
        runs.append(model.name)
        return original(model, executable, toolchain)

    monkeypatch.setattr(kr, "_run", counting)
    robot = load_robot("two_link")
    heavy = robot.with_masses([4.0, 1.5])
    nominal, edited = symbolic_dynamics(robot.model), symbolic_dynamics(heavy.model)
    assert len(runs) <= 1  # at most one run (none if an earlier process cached two_link)
    assert nominal.rnea is edited.rnea  # one set of Functions ...
    assert not np.array_equal(nominal.params, edited.params)  # ... each model its parameters
    # Thesis eq. (4.8) with m1 = 4 kg, m2 = 1.5 kg through the shared Functions.
    q = np.array([0.3, -0.7])
    _, _, gravity = thesis_dynamics(q, np.zeros(2), m1=4.0, m2=1.5)
    tau = np.asarray(edited.gravity(q, edited.params), dtype=float).ravel()
    np.testing.assert_allclose(tau, gravity, atol=1e-11)


# -- the wheels, read without importlib.metadata --------------------------------------------------
def test_the_wheels_read_from_their_folders_are_those_importlib_metadata_reads() -> None:
    # Same versions, same digest: the kernel's cache key (and every built kernel) stays.
    assert kb._wheels_from_folders() == kb._wheels_from_metadata()
    assert len(kb._wheels_from_folders().digest) == 64  # type: ignore[union-attr]


def test_finding_the_toolchain_imports_no_importlib_metadata() -> None:
    code = (
        "import sys\nfrom fbl_pin.symbolic import find_toolchain\nfind_toolchain()\n"
        "print('importlib.metadata' in sys.modules)"
    )
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(SOURCE), os.environ.get("PYTHONPATH", "")])
    )
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert run.stdout.strip() == "False", run.stderr


def _fake_site(folder: Path, record: str = "a.py,sha256=abc,1\n") -> Path:
    """A site-packages folder holding only the metadata of the kernel's distributions."""
    for distribution, version in (
        ("pin", "9.1.0"),
        ("casadi", "9.2.0"),
        ("libpinocchio", "9.1.0"),
        ("cmeel_boost", "9.3.0"),
    ):
        info = folder / f"{distribution}-{version}.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {distribution}\nVersion: {version}\n\nVersion: 0.0\n"
        )
        (info / "RECORD").write_text(f"{distribution}/{record}")
        (info / "WHEEL").write_text(f"Wheel-Version: 1.0\nTag: py3-none-{distribution}\n")
    return folder


def test_changed_wheels_change_the_digest_and_miss_the_kernel(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = _fake_site(tmp_path / "site")
    monkeypatch.setattr(sys, "path", [str(site)])
    wheels = kb._wheels_from_folders()
    assert wheels == kb._wheels_from_metadata()  # also for other files than the real ones
    assert (wheels.pin_version, wheels.casadi_version) == ("9.1.0", "9.2.0")  # type: ignore[union-attr]
    # One installed file's hash changes in casadi's RECORD: another digest ...
    record = site / "casadi-9.2.0.dist-info" / "RECORD"
    record.write_text(record.read_text().replace("abc", "abd"))
    changed = kb._wheels_from_folders()
    assert changed is not None and changed.digest != wheels.digest  # type: ignore[union-attr]
    assert changed == kb._wheels_from_metadata()
    # ... so another kernel key: the entry (and the Functions cached in it) is not found.
    monkeypatch.undo()
    toolchain = kb.find_toolchain()
    sources = kb._read_sources()
    root = build_kernel().parent.parent
    assert kb._find_built_entry(root, sources, toolchain) is not None
    other = dataclasses.replace(toolchain, wheels_digest=changed.digest)
    assert kb._find_built_entry(root, sources, other) is None


def test_distributions_not_in_plain_folders_are_left_to_importlib_metadata(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = _fake_site(tmp_path / "site")
    archive = tmp_path / "packages.zip"
    archive.write_bytes(b"PK\x05\x06" + b"\0" * 18)  # an empty zip archive on sys.path
    monkeypatch.setattr(sys, "path", [str(archive), str(site)])
    assert kb._wheels_from_folders() is None
    egg = tmp_path / "eggs"
    (egg / "casadi-9.2.0.egg-info").mkdir(parents=True)
    monkeypatch.setattr(sys, "path", [str(egg), str(site)])
    assert kb._wheels_from_folders() is None  # an egg-info comes first: not read here
    monkeypatch.setattr(sys, "path", [str(tmp_path / "missing"), str(site)])
    assert kb._wheels_from_folders() is not None  # a missing folder is skipped, as there


def test_a_second_search_for_the_kernel_checks_the_entry_found_first(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    build_kernel()
    searches: list[Path] = []
    original = kb._search_built_entry

    def counting(root, sources, toolchain, damaged):  # type: ignore[no-untyped-def]
        searches.append(root)
        return original(root, sources, toolchain, damaged)

    monkeypatch.setattr(kb, "_search_built_entry", counting)
    monkeypatch.setattr(kb, "_found_entries", {})
    assert kb.kernel_is_built() and kb.kernel_is_built()
    assert build_kernel().is_file()
    assert len(searches) == 1  # once per process; later calls re-check that entry only
