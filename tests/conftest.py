from __future__ import annotations

import os
import shutil
import socket
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import settings

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path

ROOT = Path(__file__).resolve().parent.parent

# Property tests draw the same examples on every run (a test never fails at random and blocks a
# landing: test_formats once did, on a rare draw). To look for new counterexamples, run
# ``HYPOTHESIS_PROFILE=explore make test`` (fresh random draws each run) and pin what it finds
# with ``@example``.
settings.register_profile("cellbrain", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "cellbrain"))


@pytest.fixture(scope="session")
def flags() -> cellbrain.FlagSet:
    return cellbrain.load_flags(default_flags_path())


@pytest.fixture(scope="session")
def rules(flags: cellbrain.FlagSet) -> cellbrain.RuleSet:
    return cellbrain.load_rules(default_rules_path(), flags=flags)


@pytest.fixture
def write(tmp_path: Path) -> Callable[[str, str], Path]:
    """Write text to a file in tmp_path and return its path."""

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return _write


@pytest.fixture(autouse=True)
def _registries_as_they_were():
    """Plugins loaded by one test (the examples register policies) do not leak into the next."""
    from cellbrain.plugins import isolated

    with isolated():
        yield


# -- a real PostgreSQL server, started here ------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def postgres():
    import tempfile

    if shutil.which("initdb") is None or shutil.which("pg_ctl") is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl) on PATH")
    pytest.importorskip("psycopg", reason="the [postgres] extra (psycopg) is not installed")
    root = Path(tempfile.mkdtemp(prefix="cellbrain-pg-"))  # in /tmp: the postgres user can reach it
    data = root / "data"
    as_user: list[str] = []
    if os.geteuid() == 0:  # the server refuses to run as root: run it as the postgres user
        if shutil.which("runuser") is None:
            pytest.skip("running as root without runuser: cannot start PostgreSQL as another user")
        shutil.chown(root, "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    port = _free_port()
    subprocess.run(
        [*as_user, "initdb", "-D", str(data), "-A", "trust", "-U", "postgres"],
        check=True,
        capture_output=True,
    )
    log = root / "log.txt"
    opts = f"-p {port} -k {root} -c listen_addresses=127.0.0.1"
    subprocess.run(
        [*as_user, "pg_ctl", "-D", str(data), "-l", str(log), "-o", opts, "-w", "start"],
        check=True,
        capture_output=True,
    )
    try:
        yield f"postgresql://postgres@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*as_user, "pg_ctl", "-D", str(data), "-m", "fast", "stop"], capture_output=True)
        shutil.rmtree(root, ignore_errors=True)
