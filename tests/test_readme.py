"""The README's commands and example are the ones that work."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_setup_block_is_the_ci_one():
    block = README.split("<!-- setup -->\n```\n", 1)[1].split("```", 1)[0].splitlines()
    assert block == [
        'python3 -m venv .venv && .venv/bin/pip install -e ".[dev]"',
        ".venv/bin/python -m pytest -n 2 --nbmake",
    ]


def test_python_example_prints_what_it_says():
    code = README.split("```python\n", 1)[1].split("```", 1)[0]
    expected = [
        [float(x) for x in re.findall(r"[-+]?\d\.\d+(?:e[-+]\d+)?", comment)]
        for comment in re.findall(r"print\(.*?\)\s+# \[(.*?)\]", code)
    ]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, "README.md", "exec"), {})
    lines = printed.getvalue().strip().splitlines()
    assert len(lines) == len(expected) == 2
    for line, numbers in zip(lines, expected, strict=True):
        values = [float(x) for x in re.findall(r"[-+]?\d+\.\d+(?:e[-+]\d+)?", line)]
        np.testing.assert_allclose(values, numbers, rtol=5e-3)  # the README rounds to 3 digits
