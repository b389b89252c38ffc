"""Shared fixtures: the CLI the Rust tests built (FLASHPLAN_CLI, set by scripts/test), the dev
queries, and a scratch directory."""
import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs the flashplan CLI; returns (returncode, stdout, stderr)."""
    exe = os.environ.get("FLASHPLAN_CLI") or str(ROOT / "target" / "debug" / "flashplan")
    if not Path(exe).exists():
        pytest.fail(f"the flashplan CLI is needed at {exe} (scripts/test builds it; or set FLASHPLAN_CLI)")

    def run(*args, check=True):
        p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"flashplan {' '.join(map(str, args))} failed: {p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def dev_queries():
    return ROOT / "data" / "queries-dev.json"


@pytest.fixture()
def tmp(tmp_path):
    return tmp_path


def json_lines(text):
    return [json.loads(line) for line in text.splitlines() if line.strip()]
