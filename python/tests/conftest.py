"""Shared fixtures: the `reckon` CLI of the installed wheel, a small simulated recording, and
the Husky bag of robot_localization (tests that need it skip without RECKON_TEST_DATA)."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

HUSKY_TF = "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327"


def reckon_bin() -> str:
    exe = os.environ.get("RECKON_BIN") or shutil.which("reckon")
    if not exe:
        pytest.fail("the wheel's `reckon` script is not on PATH (activate the venv)")
    return exe


def cli(*args, check=True):
    """Runs the CLI; returns the CompletedProcess (text)."""
    p = subprocess.run([reckon_bin(), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"reckon {' '.join(map(str, args))} failed: {p.stderr}")
    return p


def cli_json(*args):
    return json.loads(cli(*args, "--json").stdout)


@pytest.fixture(scope="session")
def sim_mcap(tmp_path_factory) -> Path:
    """120 s of the default scenario, written by the CLI."""
    p = tmp_path_factory.mktemp("sim") / "sim.mcap"
    cli("simulate", "--duration", "120", "--seed", "7", "-o", p)
    return p


@pytest.fixture(scope="session")
def husky() -> Path:
    d = os.environ.get("RECKON_TEST_DATA")
    if not d or not (Path(d) / "robot_localization/test1.bag").exists():
        pytest.skip("RECKON_TEST_DATA with robot_localization/test1.bag is not set")
    return Path(d) / "robot_localization"
