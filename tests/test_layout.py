"""README's layout table against the tree, and the rules of docs/architecture.md that keep the rooms apart.

Both read files only (git's list of tracked files, the sources' import statements): nothing is imported.
"""
from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path, PurePosixPath

import pytest

REPO = Path(__file__).resolve().parents[1]
#: folders whose modules are code a newcomer must find in the table
CODE_ROOTS = ("fmus", "orchestrator", "boostsim", "ssp", "tools")
MODULE_SUFFIXES = (".py", ".c", ".h")
#: a backticked token that names a file or folder (not a command or a function)
PATH_TOKEN = re.compile(r"^[\w.-]+(/[\w.-]+)*(/|\.(py|c|h|ssd|toml))$")
#: the mission's component names, which the engine must not know
MISSION_NAMES = ("Vehicle", "Guidance", "GuidanceC", "BoostAscent")


def tracked() -> list[PurePosixPath]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [PurePosixPath(line) for line in out.splitlines() if (REPO / line).exists()]


def layout_rows() -> dict[str, str]:
    """README's layout table: path -> the row's description."""
    text = (REPO / "README.md").read_text()
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"^\| `([^`]+)` \| (.*) \|$", line)
        if m:
            rows[m.group(1)] = m.group(2)
    assert rows, "README.md has no layout table under '## Layout'"
    return rows


def named_in(description: str) -> list[str]:
    return [t for t in re.findall(r"`([^`]+)`", description) if PATH_TOKEN.match(t)]


def test_every_path_and_module_in_the_layout_table_exists() -> None:
    missing = []
    for path, description in layout_rows().items():
        if not (REPO / path).exists():
            missing.append(path)
            continue
        base = REPO / path if path.endswith("/") else (REPO / path).parent
        for token in named_in(description):
            if not (base / token).exists() and not (REPO / token).exists():  # relative to the row, or to the root
                missing.append(f"{token} (row {path})")
    assert not missing, f"README's layout table names what is not in the tree: {missing}"


def test_every_tracked_folder_and_module_is_in_the_layout_table() -> None:
    rows = layout_rows()
    files = tracked()
    unlisted = []
    top = {f.parts[0] for f in files if len(f.parts) > 1 and not f.parts[0].startswith(".")}
    unlisted += [f"{d}/" for d in sorted(top) if f"{d}/" not in rows]
    for f in files:
        if f.parts[0] not in CODE_ROOTS and f.parts[0] != "tests":
            continue
        folder = f.parent
        if len(folder.parts) == 2 and f"{folder}/" not in rows:  # e.g. fmus/vehicle/, tests/chost/
            unlisted.append(f"{folder}/")
        if f.parts[0] == "tests" or f.suffix not in MODULE_SUFFIXES or f.name == "__init__.py":
            continue
        if str(f) in rows:  # a module with a row of its own
            continue
        row = rows.get(f"{folder}/")
        if row is None or f.name not in {PurePosixPath(t).name for t in named_in(row)}:
            unlisted.append(str(f))
    assert not unlisted, f"tracked but not in README's layout table: {sorted(set(unlisted))}"


# -- the tests mirror the packages --------------------------------------------------------------------

#: what pytest does not collect by default (its ``norecursedirs``): a test folder must not be named so
NOT_COLLECTED = ("build", "dist", "node_modules", "venv", "CVS", "_darcs")


def test_every_test_module_sits_in_a_package_folder() -> None:
    """tests/ holds folders (tests/vehicle/, tests/engine/, ...), conftest.py and this file only."""
    flat = [str(f) for f in tracked() if len(f.parts) == 2 and f.parts[0] == "tests"
            and f.name not in ("conftest.py", "test_layout.py")]
    assert not flat, f"test files outside a package folder: {flat}"


def test_no_test_folder_shadows_a_package_or_escapes_collection() -> None:
    """``tests/`` is on sys.path while the suite runs, so a folder tests/orchestrator/ would be imported as
    the (namespace) package ``orchestrator`` wherever the checkout itself is not on sys.path; a folder
    named like one of pytest's ``norecursedirs`` (e.g. build/) would silently not be collected."""
    packages = {f.parts[0] for f in tracked() if len(f.parts) > 1 and f.name == "__init__.py"}
    folders = {f.parts[1] for f in tracked() if len(f.parts) > 2 and f.parts[0] == "tests"}
    assert packages and folders
    assert not folders & packages, f"test folders named like a package: {sorted(folders & packages)}"
    assert not folders & set(NOT_COLLECTED), f"test folders pytest skips: {sorted(folders & set(NOT_COLLECTED))}"


def test_the_session_fixtures_are_defined_once() -> None:
    """The products and hosts of tests/conftest.py are built once: no other file defines a fixture of that name."""
    def fixtures(path: Path) -> set[str]:
        tree = ast.parse(path.read_text())
        return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                and any("fixture" in ast.unparse(d) for d in n.decorator_list)}

    shared = fixtures(REPO / "tests" / "conftest.py")
    assert {"build_dir", "host", "ramp_fmus"} <= shared
    again = [f"{f}: {sorted(fixtures(REPO / f) & shared)}" for f in tracked()
             if f.parts[0] == "tests" and f.suffix == ".py" and str(f) != "tests/conftest.py"
             and fixtures(REPO / f) & shared]
    assert not again, f"redefined session fixtures of tests/conftest.py: {again}"


# -- the rules of docs/architecture.md ---------------------------------------------------------------

def imports(path: Path) -> set[str]:
    """Absolute module names ``path`` imports (relative imports stay inside their package)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def sources(folder: str) -> list[Path]:
    return [REPO / f for f in tracked() if f.parts[0] == folder.split("/")[0] and str(f).startswith(folder)
            and f.suffix == ".py"]


def offenders(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    bad = []
    for path in sources(folder):
        hits = sorted(n for n in imports(path) if any(n == f or n.startswith(f + ".") for f in forbidden))
        if hits:
            bad.append(f"{path.relative_to(REPO)}: {', '.join(hits)}")
    return bad


def test_the_engine_imports_no_model_and_no_application() -> None:
    assert sources("orchestrator/")
    assert not offenders("orchestrator/", ("fmus", "boostsim")), "orchestrator/ must stay generic"


def test_the_engine_names_no_component_of_the_mission_in_code() -> None:
    """String constants of orchestrator/ (docstrings and comments aside) never name the mission's components."""
    bad = []
    for path in sources("orchestrator/"):
        tree = ast.parse(path.read_text())
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
                      and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
                if any(re.search(rf"\b{name}\b", node.value) for name in MISSION_NAMES):
                    bad.append(f"{path.relative_to(REPO)}:{node.lineno}: {node.value[:60]!r}")
    assert not bad, bad


def test_truth_never_reads_flight_software() -> None:
    assert sources("fmus/vehicle/")
    assert not offenders("fmus/vehicle/", ("fmus.guidance", "fmus.guidance_c")), \
        "the truth model must not import the guidance"


def test_fmu_code_imports_no_build_tooling_and_no_engine() -> None:
    assert sources("fmus/")
    assert not offenders("fmus/", ("boostsim", "orchestrator")), "FMU code must run in any host"


def test_fmu_code_imports_no_analysis_library() -> None:
    """Dask, CasADi, matplotlib are command-line tools, never inside an FMU (docs/architecture.md)."""
    assert not offenders("fmus/", ("dask", "distributed", "casadi", "matplotlib", "rich", "pyfunnel"))
