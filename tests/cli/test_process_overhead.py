"""What ``boostsim`` spends around a command, kept out: the interpreter's teardown (:func:`boostsim.cli.console`
skips it but keeps what a normal exit does: the exit code, every line written, also into a pipe, the exit
handlers) and imports a command does not need."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# the console entry point as pip's script calls it, with an exit handler that leaves a mark
SCRIPT = """
import atexit, sys
from pathlib import Path
mark = Path(sys.argv[1])
atexit.register(lambda: mark.write_text("ran"))
sys.argv = ["boostsim", *sys.argv[2:]]
from boostsim.cli import console
sys.exit(console())
"""


def console(tmp_path: Path, *args: str) -> tuple[subprocess.CompletedProcess, Path]:
    mark = tmp_path / "atexit.txt"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # a pipe's stdout is then buffered
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(mark), *args], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    return done, mark


@pytest.mark.parametrize("case", ["ok", "usage error"])
def test_exit_code_output_and_exit_handlers(tmp_path: Path, ssp: Path, case: str):
    target = ssp if case == "ok" else tmp_path / "nothere.ssp"
    done, mark = console(tmp_path, "validate", str(target))
    assert done.returncode == (0 if case == "ok" else 2), done.stderr
    if case == "ok":
        assert done.stdout.splitlines()[-1] == f"{target}: valid"  # the last line, flushed
    else:
        assert "nothere.ssp" in done.stderr
    assert mark.read_text() == "ran"


def test_a_run_writes_everything_into_a_pipe(tmp_path: Path, ssp: Path):
    done, mark = console(tmp_path, "run", str(ssp), "--stop-time", "1", "--no-progress", "--out", str(tmp_path / "o"))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == f"summary: {tmp_path / 'o' / 'summary.json'}"  # the last line, flushed
    assert (tmp_path / "o" / "summary.json").is_file() and mark.read_text() == "ran"


def test_parsing_a_command_does_not_import_the_regress_package():
    """Registering ``boostsim regress``'s options must not import it (~20-30 ms of every command)."""
    probe = ("import sys; from boostsim.cli import _parser; _parser().parse_args(['regress', '--case', 'x']); "
             "print(sorted(m for m in sys.modules if m.startswith('boostsim.regress')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60)
    assert done.stdout.strip() == "[]"
