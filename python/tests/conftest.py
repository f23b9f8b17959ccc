"""Shared fixtures: the `biped` binary built from the same sources (for byte comparisons)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def biped_cli():
    """A function running `biped ARGS` and returning its standard output; the binary is
    $BIPED_BIN, else target/release/biped under $CARGO_TARGET_DIR or the repository."""
    candidates = [os.environ.get("BIPED_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
    candidates += [str(Path(target) / "release" / "biped"), shutil.which("biped")]
    exe = next((c for c in candidates if c and Path(c).is_file()), None)
    if exe is None:
        pytest.fail("no biped binary: run `cargo build --release` first or set BIPED_BIN")

    def run(*args):
        p = subprocess.run([exe, *args], capture_output=True, text=True, check=True)
        return p.stdout

    return run
