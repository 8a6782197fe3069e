"""Shared fixtures of the terraingen Python tests: the command-line binary the bindings are
compared with, and small terrains.

The CLI is found through the environment variable ``TERRAINGEN_CLI`` or as
``target/release/terraingen`` of this repository (``cargo build --release`` at the root).
Tests that compare with it FAIL, never skip, when it is missing: a silent skip would hide
the very equality they check.
"""

import os
import pathlib
import subprocess

import pytest

import terraingen

REPO = pathlib.Path(__file__).resolve().parents[2]


def cli_path() -> pathlib.Path:
    """The terraingen binary: ``$TERRAINGEN_CLI`` or ``<repo>/target/release/terraingen``."""
    given = os.environ.get("TERRAINGEN_CLI")
    path = pathlib.Path(given) if given else REPO / "target" / "release" / "terraingen"
    return path


@pytest.fixture(scope="session")
def cli():
    """Runs the CLI with the given arguments in a folder; fails the test if it exits non-zero
    or is missing."""
    path = cli_path()
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(
            f"the terraingen CLI is missing at {path}: run `cargo build --release` at the "
            "repository root, or set TERRAINGEN_CLI to the binary",
            pytrace=False,
        )

    def run(*args, cwd):
        done = subprocess.run(
            [str(path), *map(str, args)], cwd=cwd, capture_output=True, text=True
        )
        assert done.returncode == 0, f"terraingen {' '.join(map(str, args))}: {done.stderr}"
        return done

    return run


@pytest.fixture(scope="session")
def small():
    """A 6 x 6-tile terrain with overhangs (seed 3), generated once."""
    return terraingen.generate(seed=3, grid=(6, 6))


# In CI every optional consumer is installed, so a skipped test means a missing package, not
# a choice: with TERRAINGEN_ALLOWED_SKIPS set (a regular expression), the session fails when a
# test is skipped for a reason that does not match it (.ci/run allows only Isaac Lab's, whose
# sources need torch).
_SKIPS = []


def pytest_runtest_logreport(report):
    if report.skipped:
        _SKIPS.append((report.nodeid, str(report.longrepr)))


def pytest_sessionfinish(session, exitstatus):
    import re

    allowed = os.environ.get("TERRAINGEN_ALLOWED_SKIPS")
    if allowed is None:
        return
    bad = [(n, why) for n, why in _SKIPS if not re.search(allowed, why)]
    if bad:
        for n, why in bad:
            print(f"\nFAIL: skipped, but TERRAINGEN_ALLOWED_SKIPS={allowed!r} does not allow it: "
                  f"{n}: {why}")
        session.exitstatus = 1
