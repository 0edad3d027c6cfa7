"""One kernel build shared by virtual environments whose wheels are identical.

The cache key holds the wheels' content (their ``RECORD``, which lists the SHA-256 of
every installed file), not the folders they are installed in, and the kernel runs with the current
environment's library folders first on ``LD_LIBRARY_PATH``, which its ``RUNPATH`` yields
to. These tests check the digest (same wheels, other folders: same key; one file changed:
other key) and, on the real kernel, that the dynamic loader takes the
libraries from the folders :func:`kernel_environment` names.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
from pathlib import Path

import pytest

from fbl_pin.symbolic import build_kernel, find_toolchain
from fbl_pin.symbolic import kernel_build as kb

RECORD = """\
cmeel.prefix/include/pinocchio/algorithm/aba.hpp,sha256=7QBkQiMuGCj_vFa2uCu79MOigRkUsAKXpmZwT951Q7A,6190
cmeel.prefix/lib/libpinocchio_default.so,sha256=GauJIGFuYQplWt4XDA4LBBkzv-YtH3DVMjyucu5aQJc,15392
libpinocchio-4.1.0.dist-info/INSTALLER,sha256=zuuue4knoyJ-UwPPXg8fezS7VCrXJQrAP7zeNuwvFQg,4
libpinocchio-4.1.0.dist-info/RECORD,,
"""


def test_the_digest_is_that_of_the_records() -> None:
    # Same RECORD (same files, same hashes), wherever installed: same digest.
    record = RECORD.encode()
    assert kb.wheels_digest([("libpinocchio", record)]) == kb.wheels_digest(
        [("libpinocchio", bytes(record))]
    )
    assert len(kb.wheels_digest([("libpinocchio", record)])) == 64


def test_one_changed_file_changes_the_digest() -> None:
    patched = RECORD.replace("GauJIGFuYQ", "GauJIGFuYR").encode()
    assert kb.wheels_digest([("libpinocchio", RECORD.encode())]) != kb.wheels_digest(
        [("libpinocchio", patched)]
    )
    # The same RECORD under another distribution's name is another set of wheels.
    assert kb.wheels_digest([("libpinocchio", RECORD.encode())]) != kb.wheels_digest(
        [("casadi", RECORD.encode())]
    )


def test_the_key_follows_the_wheels_not_their_folders() -> None:
    toolchain = find_toolchain()
    assert len(toolchain.wheels_digest) == 64  # the installed wheels all have a RECORD
    sources = kb._read_sources()
    elsewhere = dataclasses.replace(
        toolchain,
        include_dirs=tuple(Path("/other/venv") / p.name for p in toolchain.include_dirs),
        library_dirs=tuple(Path("/other/venv") / p.name for p in toolchain.library_dirs),
    )
    key = kb._cache_key(sources, toolchain, "c++ 12")
    assert kb._cache_key(sources, elsewhere, "c++ 12") == key
    other_wheels = dataclasses.replace(toolchain, wheels_digest="0" * 64)
    assert kb._cache_key(sources, other_wheels, "c++ 12") != key
    # Without RECORDs the folders key the build, as before.
    unknown = dataclasses.replace(toolchain, wheels_digest="")
    moved = dataclasses.replace(elsewhere, wheels_digest="")
    assert kb._cache_key(sources, unknown, "c++ 12") != kb._cache_key(sources, moved, "c++ 12")


def test_kernel_environment_puts_this_environments_libraries_first(monkeypatch) -> None:
    monkeypatch.setenv("LD_LIBRARY_PATH", "/usr/local/lib")
    toolchain = find_toolchain()
    folders = kb.kernel_environment(toolchain)["LD_LIBRARY_PATH"].split(os.pathsep)
    assert folders == [*map(str, toolchain.library_dirs), "/usr/local/lib"]


@pytest.mark.kernel
def test_kernel_loads_the_libraries_of_the_environment_it_runs_in(tmp_path: Path) -> None:
    # Another environment with identical wheels: its library folders hold the same files
    # (links to them here). The loader must take them from there, not from the RUNPATH
    # of the environment that built the kernel.
    toolchain = find_toolchain()
    executable = build_kernel()
    libraries = tmp_path / "other-venv-lib"
    libraries.mkdir()
    for folder in toolchain.library_dirs:
        for name in ("libpinocchio_default.so*", "libboost_serialization.so*", "libcasadi.so*"):
            for library in folder.glob(name):
                (libraries / library.name).symlink_to(library)
    other = dataclasses.replace(toolchain, library_dirs=(libraries,))
    environment = {**kb.kernel_environment(other), "LD_DEBUG": "libs"}
    result = subprocess.run(
        [str(executable), "--version"], capture_output=True, text=True, env=environment
    )
    assert result.stdout.strip() == kb.version_line(toolchain)
    loaded = [
        line.split("calling init: ")[1]
        for line in result.stderr.splitlines()
        if "calling init: " in line
    ]
    for name in ("libpinocchio_default.so", "libboost_serialization.so", "libcasadi.so"):
        paths = [path for path in loaded if Path(path).name.startswith(name)]
        assert paths, f"{name} was not loaded"
        assert all(path.startswith(str(libraries)) for path in paths), paths
