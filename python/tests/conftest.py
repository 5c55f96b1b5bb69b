"""Shared fixtures of the granhcs pytest suite: the CLI binary to compare with (GRANHCS_BIN,
set by tests/all/python.rs) and small, quick systems (n = 100..300, a few tens of cpp)."""

import json
import os
import shutil
import subprocess

import pytest


def cli_path():
    """The granhcs-gpu binary: $GRANHCS_BIN, else one on the PATH, else None."""
    return os.environ.get("GRANHCS_BIN") or shutil.which("granhcs-gpu")


@pytest.fixture
def cli():
    """Run the CLI: cli(*args) -> (returncode, stdout, stderr). Skips when there is none,
    unless GRANHCS_REQUIRE_PYTHON=1 (then a missing binary is a failure)."""
    path = cli_path()
    if path is None:
        if os.environ.get("GRANHCS_REQUIRE_PYTHON") == "1":
            pytest.fail("GRANHCS_BIN is not set and no granhcs-gpu is on the PATH")
        pytest.skip("no granhcs-gpu binary to compare with")

    def call(*args):
        p = subprocess.run([path, *map(str, args)], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    return call


def cli_error(stderr):
    """The CLI's one error line without its 'error: '."""
    lines = [l for l in stderr.splitlines() if l.startswith("error: ")]
    assert len(lines) == 1, stderr
    return lines[0][len("error: "):]


def load(path):
    with open(path) as f:
        return json.load(f)
