"""Caches that repair themselves: damaged files, unwritable folders, odd compilers, SIGTERM.

Every test works in a temporary cache (``XDG_CACHE_HOME`` or ``cache_dir`` under
``tmp_path``). The kernel tests copy the already-built kernel entry into it and never
rebuild it: where a rebuild would start, the build step is replaced by a stub that records
the request.

Unwritable caches: the tests run as root, where ``chmod 0o500`` does not stop writes, so a
cache folder is made impossible to create by putting it under a regular file
(``mkdir`` then fails with ``NotADirectoryError``, whoever runs it). The ``chmod`` variant
runs only for a non-root user.
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from fbl_pin.exceptions import CompilationError, KernelError
from fbl_pin.symbolic import build_kernel, run_kernel
from fbl_pin.symbolic import kernel_build as kb
from fbl_pin.toolchain import CSource, build_library, compile_function, find_compiler, generate_c
from fbl_pin.toolchain import build as toolchain_build
from fbl_pin.toolchain.build import library_mismatch, manifest_path
from fbl_pin.toolchain.cache import (
    file_fingerprint,
    read_manifest,
    terminate_cleanly,
    write_manifest,
)

TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "urdf" / "two_link.urdf"

# A tiny C library that does not depend on the code generator.
TWICE = CSource(
    name="hostile_twice",
    source='#include "hostile_twice.h"\ndouble hostile_twice(double x) { return 2.0 * x; }\n',
    header="double hostile_twice(double x);\n",
)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty per-test XDG cache; CC and CXX unset."""
    folder = tmp_path / "xdg"
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("CXX", raising=False)
    return folder


def _twice(library: Path) -> float:
    function = ctypes.CDLL(str(library)).hostile_twice
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.c_double]
    return float(function(21.0))


def _script(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    path.chmod(0o755)
    return path


# -- generated C libraries -----------------------------------------------------------------


def _law() -> ca.Function:
    q = ca.SX.sym("q", 3)
    v = ca.SX.sym("v", 3)
    tau = ca.vertcat(ca.sin(q[0]) * v[1], q[1] * q[2] - ca.cos(v[0]), ca.exp(-(q[2] ** 2)))
    return ca.Function("hostile_law", [q, v], [tau], ["q", "v"], ["tau"])


@pytest.mark.codegen
@pytest.mark.parametrize("damage", ["garbage", "same_size_garbage", "truncated", "no_manifest"])
def test_damaged_library_is_rebuilt_and_gives_casadis_numbers(cache: Path, damage: str) -> None:
    law = _law()
    library = build_library(generate_c(law))  # built, not loaded: safe to damage in place
    assert library_mismatch(library) is None
    manifest = manifest_path(library)
    recorded = read_manifest(manifest) or {}
    assert {k: recorded[k] for k in ("size", "sha256")} == file_fingerprint(library)
    size = library.stat().st_size
    if damage == "garbage":
        library.write_bytes(b"this is not an ELF file\n")
    elif damage == "same_size_garbage":
        library.write_bytes(os.urandom(size))
    elif damage == "truncated":
        library.write_bytes(library.read_bytes()[: size // 2])
    else:
        manifest.unlink()
    assert library_mismatch(library) is not None

    compiled = compile_function(law)  # rebuilt, then loaded

    assert library_mismatch(library) is None
    assert library.stat().st_size == size
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, v = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            np.asarray(compiled(q, v)), np.asarray(law(q, v)), rtol=1e-14, atol=1e-14
        )


@pytest.mark.codegen
def test_library_that_matches_a_forged_manifest_but_does_not_load(cache: Path) -> None:
    law = _law()
    library = build_library(generate_c(law))
    library.write_bytes(b"garbage with a matching manifest")
    write_manifest(manifest_path(library), file_fingerprint(library))
    with pytest.raises(CompilationError, match=rf"cannot load .*{library.parent.name}"):
        compile_function(law)


def test_unwritable_codegen_cache_names_the_folder(tmp_path: Path, monkeypatch) -> None:
    # Root ignores permission bits: a cache under a regular file cannot be created by anyone.
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(CompilationError, match="cannot write the compiled law") as info:
        build_library(TWICE)
    message = str(info.value)
    assert str(blocker / "fbl_pin" / "codegen") in message
    assert "XDG_CACHE_HOME" in message
    assert isinstance(info.value.__cause__, OSError)


def test_full_codegen_cache_raises_compilation_error(cache: Path, monkeypatch) -> None:
    def full(path: Path, data: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(toolchain_build, "write_manifest", full)
    with pytest.raises(CompilationError, match="No space left on device") as info:
        build_library(TWICE)
    folder = next((cache / "fbl_pin" / "codegen").iterdir())
    assert str(folder) in str(info.value)
    # No manifest was written, so the library is not trusted: it will be rebuilt.
    assert library_mismatch(folder / "libhostile_twice.so") is not None
    assert not [path for path in folder.iterdir() if path.is_dir()]  # scratch folder removed


@pytest.mark.parametrize("launcher", ["env", "ccache"])
def test_compiler_launcher_in_cc(cache: Path, tmp_path: Path, monkeypatch, launcher: str) -> None:
    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc is not None, "the tests need gcc (apt-get install gcc)"
    if launcher == "ccache" and shutil.which("ccache") is None:
        # A stand-in with ccache's interface: run the compiler given as first argument.
        log = tmp_path / "ccache.log"
        _script(tmp_path / "bin" / "ccache", f'#!/bin/sh\necho "$@" >> "{log}"\nexec "$@"\n')
        monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("CC", f"{launcher} {Path(gcc).name}")
    command = find_compiler()
    assert command == f"{shutil.which(launcher)} {Path(gcc).name}"
    library = build_library(TWICE)
    assert _twice(library) == 42.0
    if (tmp_path / "ccache.log").exists():
        assert "-std=c99" in (tmp_path / "ccache.log").read_text()  # it went through ccache


def test_quoted_compiler_path_with_a_space(cache: Path, tmp_path: Path, monkeypatch) -> None:
    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc is not None, "the tests need gcc (apt-get install gcc)"
    folder = tmp_path / "my compilers"
    folder.mkdir()
    (folder / "gcc").symlink_to(gcc)
    monkeypatch.setenv("CC", f"'{folder / 'gcc'}'")
    assert _twice(build_library(TWICE)) == 42.0
    monkeypatch.setenv("CC", "'unbalanced")
    with pytest.raises(CompilationError, match="cannot parse"):
        find_compiler()
    monkeypatch.setenv("CC", "no-such-launcher-fbl gcc")
    with pytest.raises(CompilationError, match=r"no C compiler found.*no-such-launcher-fbl"):
        find_compiler()


# -- SIGTERM -------------------------------------------------------------------------------

SLOW_COMPILER = """#!/bin/sh
# Answers --version; otherwise records its pid (atomically) and sleeps where a compile runs.
if [ "$1" = "--version" ]; then echo "slow-compiler 1.0"; exit 0; fi
echo $$ > "{marker}.tmp" && mv "{marker}.tmp" "{marker}"
exec sleep 120
"""


def _terminate_when_compiling(process: subprocess.Popen[str], marker: Path) -> tuple[int, str]:
    """Wait until the fake compiler runs, SIGTERM the build; return its pid and stderr."""
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the build never reached the compiler"
        time.sleep(0.05)
    pid = int(marker.read_text())
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    return pid, stderr


def _assert_gone(pid: int) -> None:
    deadline = time.monotonic() + 10
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        assert time.monotonic() < deadline, f"the compiler (pid {pid}) survived the build"
        time.sleep(0.05)


def _temporary_folders(root: Path) -> list[Path]:
    return [path for path in root.rglob("*") if path.is_dir() and path.name.startswith(".")]


@pytest.fixture
def slow_compiler(tmp_path: Path) -> tuple[Path, Path]:
    marker = tmp_path / "compiling.pid"
    return _script(tmp_path / "slow-cc", SLOW_COMPILER.format(marker=marker)), marker


def test_sigterm_during_library_build_leaves_no_temporary_folder(
    tmp_path: Path, slow_compiler: tuple[Path, Path]
) -> None:
    compiler, marker = slow_compiler
    cache = tmp_path / "xdg"
    code = (
        "from fbl_pin.toolchain import CSource, build_library\n"
        f"build_library(CSource({TWICE.name!r}, {TWICE.source!r}, {TWICE.header!r}))\n"
    )
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "CC": str(compiler)}
    process = subprocess.Popen(
        [sys.executable, "-c", code], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        # While the compiler runs, the build's scratch folder exists in the cache ...
        deadline = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _temporary_folders(cache / "fbl_pin" / "codegen")
        pid, stderr = _terminate_when_compiling(process, marker)
    finally:
        if process.poll() is None:
            process.kill()
    # ... and SIGTERM removes it (and stops the compiler); the process still ends.
    assert _temporary_folders(cache) == []
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert not list(cache.rglob("*.so"))
    _assert_gone(pid)


def test_sigterm_during_kernel_build_leaves_no_temporary_folder(
    tmp_path: Path, slow_compiler: tuple[Path, Path]
) -> None:
    compiler, marker = slow_compiler
    root = tmp_path / "kernel-cache"
    code = (
        "from pathlib import Path\nfrom fbl_pin.symbolic import build_kernel\n"
        f"build_kernel(cache_dir=Path({str(root)!r}), compiler={str(compiler)!r})\n"
    )
    process = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _temporary_folders(root)
        pid, stderr = _terminate_when_compiling(process, marker)
    finally:
        if process.poll() is None:
            process.kill()
    assert _temporary_folders(root) == []
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert not list(root.rglob(kb._EXECUTABLE))
    _assert_gone(pid)


def test_terminate_cleanly_restores_the_handler_and_respects_others() -> None:
    # A test runner may handle SIGTERM itself: start from the default, as in a user's script.
    runner_handler = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        _check_terminate_cleanly()
    finally:
        signal.signal(signal.SIGTERM, runner_handler)


def _check_terminate_cleanly() -> None:
    with terminate_cleanly():
        assert callable(signal.getsignal(signal.SIGTERM))
        with pytest.raises(SystemExit) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)  # the handler runs at the next bytecode
        assert info.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL

    def own(signum: int, frame: object) -> None:
        raise AssertionError("not reached")

    previous = signal.signal(signal.SIGTERM, own)
    try:
        with terminate_cleanly():
            assert signal.getsignal(signal.SIGTERM) is own  # the program's own policy wins
    finally:
        signal.signal(signal.SIGTERM, previous)

    seen: list[object] = []

    def in_thread() -> None:
        with terminate_cleanly():  # no handler can be installed here: a no-op
            seen.append(signal.getsignal(signal.SIGTERM))

    thread = threading.Thread(target=in_thread)
    thread.start()
    thread.join()
    assert seen == [signal.SIG_DFL]


# -- the kernel ----------------------------------------------------------------------------

FAKE_CXX = """#!/bin/sh
# Stands in for c++: answers --version, creates every -o target.
if [ "$1" = "--version" ]; then echo "fake-c++ 1.0"; exit 0; fi
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then printf '#!/bin/sh\\n' > "$2"; chmod +x "$2"; fi
  shift
done
"""


@pytest.fixture(scope="module")
def built_kernel() -> Path:
    """The kernel entry of the session's cache (built there on first use, as elsewhere)."""
    return build_kernel().parent


@pytest.fixture
def kernel_copy(built_kernel: Path, tmp_path: Path) -> Path:
    """A private copy of the built kernel entry; returns the copy's cache root."""
    root = tmp_path / "xdg" / "fbl_pin" / "kernel"
    shutil.copytree(built_kernel, root / built_kernel.name)
    return root


class _BuildRequested(Exception):
    pass


@pytest.fixture
def no_rebuild(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Replace the kernel's build step by a stub that records the key and raises."""
    requested: list[str] = []

    def stub(root: Path, key: str, *args: object) -> Path:
        requested.append(key)
        raise _BuildRequested(key)

    monkeypatch.setattr(kb, "_build_into", stub)
    return requested


@pytest.mark.kernel
@pytest.mark.parametrize("damage", ["truncated", "same_size_garbage"])
def test_damaged_kernel_is_detected_and_rebuilt(
    kernel_copy: Path, no_rebuild: list[str], capsys, damage: str
) -> None:
    (entry,) = kernel_copy.iterdir()
    executable = entry / kb._EXECUTABLE
    assert build_kernel(cache_dir=kernel_copy) == executable  # sound: used as it is
    manifest = read_manifest(entry / kb._MANIFEST) or {}
    assert {manifest["size"], manifest["sha256"]} == set(file_fingerprint(executable).values())
    assert no_rebuild == []

    size = executable.stat().st_size
    with executable.open("r+b") as stream:
        if damage == "truncated":
            stream.truncate(size // 3)
        else:
            stream.seek(size // 2)
            stream.write(bytes(4096))
    reason = kb.entry_mismatch(entry)
    assert reason is not None
    assert ("bytes" if damage == "truncated" else "SHA-256") in reason

    with pytest.raises(_BuildRequested):
        build_kernel(cache_dir=kernel_copy)
    assert no_rebuild == [entry.name]  # asked to rebuild that very entry
    assert f"the cached kernel {executable} is damaged" in capsys.readouterr().err


@pytest.mark.kernel
def test_damaged_kernel_without_compiler_is_reported(kernel_copy: Path) -> None:
    (entry,) = kernel_copy.iterdir()
    executable = entry / kb._EXECUTABLE
    with executable.open("r+b") as stream:
        stream.truncate(4096)
    with pytest.raises(KernelError, match=rf"cannot be run .*{entry.name}.* is damaged"):
        build_kernel(cache_dir=kernel_copy, compiler="/nonexistent/fbl-c++")
    # Run directly, the damaged executable gives the library's error, not a crash.
    model = pin.buildModelFromUrdf(str(TWO_LINK_URDF))
    with pytest.raises(KernelError, match=re.escape(str(executable))):
        run_kernel(model, executable)


@pytest.mark.kernel
def test_legacy_manifest_gets_a_fingerprint(kernel_copy: Path, no_rebuild: list[str]) -> None:
    (entry,) = kernel_copy.iterdir()
    manifest = read_manifest(entry / kb._MANIFEST) or {}
    legacy = {k: v for k, v in manifest.items() if k not in ("size", "sha256")}
    write_manifest(entry / kb._MANIFEST, legacy)
    assert build_kernel(cache_dir=kernel_copy) == entry / kb._EXECUTABLE
    upgraded = read_manifest(entry / kb._MANIFEST) or {}
    assert upgraded == {**legacy, **file_fingerprint(entry / kb._EXECUTABLE)}
    # A legacy entry whose executable does not run is rebuilt.
    write_manifest(entry / kb._MANIFEST, legacy)
    (entry / kb._EXECUTABLE).write_text("#!/bin/sh\nexit 3\n")
    with pytest.raises(_BuildRequested):
        build_kernel(cache_dir=kernel_copy)
    # And an entry without any manifest too.
    (entry / kb._MANIFEST).unlink()
    assert "manifest" in (kb.entry_mismatch(entry) or "")
    assert no_rebuild == [entry.name]


@pytest.mark.kernel
def test_cached_kernel_is_used_without_a_compiler(
    kernel_copy: Path, no_rebuild: list[str], monkeypatch
) -> None:
    (entry,) = kernel_copy.iterdir()
    expected = entry / kb._EXECUTABLE
    # In this process: a compiler that cannot be run, named or on a stripped PATH.
    assert build_kernel(cache_dir=kernel_copy, compiler="/nonexistent/fbl-c++") == expected
    monkeypatch.setenv("PATH", "/nonexistent")
    assert build_kernel(cache_dir=kernel_copy) == expected
    assert no_rebuild == []
    # Building still needs it, and says so.
    with pytest.raises(KernelError, match="cannot be run"):
        build_kernel(force=True, cache_dir=kernel_copy)


@pytest.mark.kernel
def test_no_cxx_on_path_loads_the_existing_kernel(kernel_copy: Path) -> None:
    code = (
        "import shutil, numpy as np, pinocchio as pin\n"
        "from fbl_pin.symbolic import build_kernel, symbolic_dynamics\n"
        "assert shutil.which('c++') is None and shutil.which('g++') is None\n"
        "print(build_kernel())\n"
        f"model = pin.buildModelFromUrdf({str(TWO_LINK_URDF)!r})\n"
        "sym = symbolic_dynamics(model)\n"
        "q = np.array([0.3, -0.4])\n"
        "g = np.asarray(sym.gravity(q, sym.params)).ravel()\n"
        "assert np.allclose(g, pin.computeGeneralizedGravity(model, model.createData(), q))\n"
    )
    env = {key: value for key, value in os.environ.items() if key not in ("CC", "CXX", "PATH")}
    env |= {"PATH": "/nonexistent", "XDG_CACHE_HOME": str(kernel_copy.parents[1])}
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    (entry,) = kernel_copy.iterdir()
    assert run.stdout.strip() == str(entry / kb._EXECUTABLE)
    assert "compiling the symbolic-dynamics kernel" not in run.stderr


@pytest.mark.kernel
def test_compiler_launcher_in_cxx_finds_the_same_kernel(
    kernel_copy: Path, no_rebuild: list[str], monkeypatch
) -> None:
    assert shutil.which("c++") is not None, "the tests need g++ (apt-get install g++)"
    assert kb._compiler_command("ccache g++ -O0") == ["ccache", "g++", "-O0"]
    assert kb._compiler_command("'/opt/my c++/c++'") == ["/opt/my c++/c++"]
    (entry,) = kernel_copy.iterdir()
    monkeypatch.setenv("CXX", "env c++")  # same compiler identity: same entry, no rebuild
    assert build_kernel(cache_dir=kernel_copy) == entry / kb._EXECUTABLE
    assert no_rebuild == []


def test_no_compiler_and_no_kernel_raises_kernel_error(tmp_path: Path) -> None:
    with pytest.raises(KernelError, match=r"cannot be run .*no kernel built for pin"):
        build_kernel(cache_dir=tmp_path / "empty", compiler="/nonexistent/fbl-c++")


def test_unwritable_kernel_cache_names_the_folder(tmp_path: Path, monkeypatch) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder should be")
    with pytest.raises(KernelError, match="cannot write the symbolic-dynamics kernel") as info:
        build_kernel(cache_dir=blocker / "kernel")
    assert str(blocker / "kernel") in str(info.value)
    assert "cache_dir" in str(info.value)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    with pytest.raises(KernelError, match="XDG_CACHE_HOME") as info:
        build_kernel()
    assert str(blocker / "fbl_pin" / "kernel") in str(info.value)


@pytest.fixture
def fake_cxx(tmp_path: Path) -> Iterator[str]:
    yield str(_script(tmp_path / "fake-c++", FAKE_CXX))


def test_full_kernel_cache_raises_kernel_error(tmp_path: Path, fake_cxx: str, monkeypatch) -> None:
    def full(path: Path, data: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(kb, "write_manifest", full)
    root = tmp_path / "kernel"
    with pytest.raises(KernelError, match="No space left on device") as info:
        build_kernel(cache_dir=root, compiler=fake_cxx)
    assert str(root) in str(info.value)
    assert _temporary_folders(root) == []
    assert not list(root.rglob(kb._EXECUTABLE))


def test_kernel_build_records_a_fingerprint_and_clears_dead_builds(
    tmp_path: Path, fake_cxx: str
) -> None:
    root = tmp_path / "kernel"
    key = kb._cache_key(kb._read_sources(), kb.find_toolchain(), "fake-c++ 1.0")
    dead = root / f".{key}-killed"  # what a SIGKILLed build leaves
    dead.mkdir(parents=True)
    executable = build_kernel(cache_dir=root, compiler=fake_cxx)
    assert executable == root / key / kb._EXECUTABLE
    assert not dead.exists()
    manifest = read_manifest(root / key / kb._MANIFEST) or {}
    assert manifest["compiler"] == "fake-c++ 1.0"
    assert {k: manifest[k] for k in ("size", "sha256")} == file_fingerprint(executable)
    assert kb.entry_mismatch(root / key) is None


def test_kernel_that_never_answers_is_reported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A kernel executable that hangs (a stale NFS mount, a wrong binary): the version check
    # gives up after its timeout with the library's error, not subprocess's TimeoutExpired.
    hanging = tmp_path / "fbl_pin_kernel"
    hanging.write_text("#!/bin/sh\nexec sleep 30\n")
    hanging.chmod(0o755)
    monkeypatch.setattr(kb, "_VERSION_TIMEOUT_S", 0.5)
    model = pin.buildModelFromUrdf(str(TWO_LINK_URDF))
    start = time.monotonic()
    with pytest.raises(KernelError, match=rf"{re.escape(str(hanging))} cannot be run .*timed out"):
        run_kernel(model, executable=hanging)
    assert time.monotonic() - start < 10.0  # the 0.5-s timeout, not the script's 30 s
