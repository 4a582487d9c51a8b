"""Shared fixtures: the sample sequences, the dVRK fixtures, the `lumped` program."""

import os
import pathlib
import shutil

import pytest

import lumped

REPO = pathlib.Path(__file__).resolve().parents[2]


def data_dir() -> pathlib.Path:
    """$LUMPED_DATA, else the repository's data/ (as the CLI)."""
    return pathlib.Path(os.environ.get("LUMPED_DATA", REPO / "data"))


def sequence_path(stem: str) -> pathlib.Path:
    p = data_dir() / "sequences" / f"{stem}.jsonl"
    if not p.is_file():
        pytest.fail(f"sample sequence {p} missing (set LUMPED_DATA)")
    return p


@pytest.fixture(scope="session")
def cli() -> str:
    """The `lumped` program the test command built ($LUMPED_BIN, else target/{ci,release}/lumped)."""
    for candidate in [os.environ.get("LUMPED_BIN"), REPO / "target/ci/lumped", REPO / "target/release/lumped", shutil.which("lumped")]:
        if candidate and pathlib.Path(candidate).is_file():
            return str(candidate)
    pytest.fail("the lumped program is not built: cargo build -p lumped-tools --profile ci")


@pytest.fixture(scope="session")
def dvrk_share() -> pathlib.Path:
    return REPO / "tests" / "fixtures" / "dvrk" / "share"


@pytest.fixture(scope="session")
def stationary() -> lumped.Sequence:
    return lumped.read_sequence(sequence_path("psm_stationary_seed1"))
