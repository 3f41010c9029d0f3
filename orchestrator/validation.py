"""Semantic validation: checks on the resolved :class:`~orchestrator.model.SystemModel`.

Every check appends a message ``FILE: element/attribute: what is wrong`` so that all problems of a
system are reported at once (see :func:`check_system`).  Resolution problems (unknown variables,
unit or type mismatches) come from :func:`orchestrator.model.resolve`; this module adds what can
only be judged on the whole resolved model: the master order, the experiment, parameter values
outside their FMU's range, algebraic loops.  :func:`probe_binaries` (used by :func:`validate_path`)
loads every FMU binary and initialises the system exactly as a run does, so what would fail at
t = 0 is a listed problem.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional

from .errors import SspError
from .model import SystemModel, resolve
from .ssp import System, master_choice, open_system


def check_experiment(model: SystemModel) -> list[str]:
    """The master order names components; stopTime follows startTime."""
    system = model.system
    problems = []
    for name in system.order or []:
        if name not in system.components:
            problems.append(f"{system.ssd_file}: Master/order: component '{name}' not found")
    if system.stop_time is not None and system.stop_time <= system.start_time:
        problems.append(f"{system.ssd_file}: DefaultExperiment/stopTime: must be greater than startTime")
    return problems


def check_values(model: SystemModel) -> list[str]:
    """Every parameter-set value, after unit conversion, is finite and inside its FMU's min/max."""
    problems = []
    for a in model.assignments:
        bad = a.variable.range_problem(a.value)
        if bad:
            problems.append(f"{a.origin}: {a.variable.qualified} = {bad} (after conversion to "
                            f"'{a.variable.unit_name or '1'}')")
    return problems


def check_loops(model: SystemModel) -> list[str]:
    """Algebraic loops: a connection from a component's output into its own input, or a cycle through
    connections and the direct feedthrough an FMU declares (ModelStructure/Outputs dependencies)."""
    system = model.system
    problems = []
    edges: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for link in model.links:
        if link.start.component == link.end.component:
            problems.append(f"{system.ssd_file}: {link.label}: connects an output of {link.start.component} "
                            f"to its own input (algebraic loop)")
        edges.setdefault((link.start.component, link.start.name), []).append((link.end.component, link.end.name))
    for cm in model.components.values():
        for output, inputs in cm.feedthrough.items():
            for i in inputs:
                edges.setdefault((cm.name, i), []).append((cm.name, output))
    # depth-first search for a cycle (iterative: systems may be large)
    state: dict[tuple[str, str], int] = {}
    reported: set[frozenset] = set()
    for root in list(edges):
        if state.get(root):
            continue
        stack = [(root, iter(edges.get(root, ())))]
        path = [root]
        state[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                path.pop()
                state[node] = 2
                continue
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt):] + [nxt]
                key = frozenset(cycle)
                if key not in reported:
                    reported.add(key)
                    problems.append(f"{system.ssd_file}: algebraic loop through declared direct feedthrough: "
                                    + " -> ".join(f"{c}.{v}" for c, v in cycle))
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(edges.get(nxt, ()))))
    return problems


def check_system(system: System) -> list[str]:
    """All semantic problems of a system (resolves it on the way)."""
    model = resolve(system)
    return (model.problems + check_experiment(model) + check_values(model) + check_loops(model)
            + master_choice(system).problems)  # osp:StepSizeHint needing multi-rate stepping


#: seconds the FMUs of one system get to load and initialise in :func:`probe_binaries`
PROBE_SECONDS = 300.0

def probe_binaries(system: System) -> list[str]:
    """Load, instantiate and initialise every FMU the way a run does, then free them (problems listed).

    In a separate process: an FMU that crashes (or hangs longer than :data:`PROBE_SECONDS`) while it
    loads or initialises is a listed problem naming the component and the FMI call, not the end
    of the validation."""
    import json
    import shutil
    import signal
    import subprocess
    import tempfile

    import numpy as np

    from .child import start
    from .execution import traced_call
    from .master import master_order

    work = Path(tempfile.mkdtemp(prefix="orchestrator-probe-"))
    try:
        trace_path, result_path = work / "trace.f64", work / "problems.json"
        trace_path.write_bytes(bytes(16))
        job = {"ssd": str(Path(system.ssd_path).resolve()), "trace": str(trace_path), "result": str(result_path)}
        (work / "tmp").mkdir()
        # a forked probe inherits the system, already checked: it neither reads nor checks it again (~50 ms)
        child = start("orchestrator.validation:_probe_child", job, stdout_path=work / "stdout.txt",
                      stderr_path=work / "stderr.txt", env={"TMPDIR": str(work / "tmp")}, inherit=system)
        try:
            code = child.wait(timeout=PROBE_SECONDS)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
            code = None
        finally:
            if child.poll() is None:  # interrupted (Ctrl-C) while waiting: no child left behind
                child.kill()
                child.wait()
        if code == 0 and result_path.is_file():
            problems = json.loads(result_path.read_text())
            # the probe read its .ssd on its own: report under the name this system's messages use
            return [p.replace(f"{Path(system.ssd_path).name}: ", f"{system.ssd_file}: ", 1) for p in problems]
        trace = np.fromfile(trace_path, dtype=np.float64, count=2)
        component, call, t = traced_call(trace, master_order(list(system.components), system.order))
        where = f"{system.ssd_file}: Component {component}" if component else f"{system.ssd_file}"
        during = f" during {call}" if call else ""
        if code is None:
            return [f"{where}: no answer within {PROBE_SECONDS:g} s{during} (the FMU hangs while it loads or "
                    f"initialises)"]
        if code < 0:
            try:
                sig = signal.Signals(-code).name
            except ValueError:
                sig = f"signal {-code}"
            return [f"{where}: crashed ({sig}){during}"]
        last = ((work / "stderr.txt").read_text(errors="replace").strip().splitlines() or [""])[-1][:300]
        return [f"{where}: the process loading the FMUs exited with code {code}{during}: {last}".rstrip(": ")]
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _probe_child(job: dict, early: Optional[list[int]] = None) -> int:
    """The probe's child process (:func:`orchestrator.child.start`): problems written to ``job["result"]``."""
    import json
    import signal

    import numpy as np

    for s in (signal.SIGINT, signal.SIGTERM):  # as any process: a signal ends the probe
        signal.signal(s, signal.SIG_DFL if s == signal.SIGTERM else signal.default_int_handler)
    if early:
        return 128 + early[0]
    from .child import inherited as inherited_system

    inherited = inherited_system()  # (its extracted files belong to the parent, which removes them)
    system = inherited if inherited is not None else open_system(job["ssd"])
    try:
        trace = np.memmap(job["trace"], dtype=np.float64, mode="r+", shape=(2,))
        problems = _probe_here(system, trace, checked=inherited is not None)
    finally:
        if inherited is None:
            system.close()
    Path(job["result"]).write_text(json.dumps(problems))
    return 0


def _probe_here(system: System, trace: Any = None, checked: bool = False) -> list[str]:
    """:func:`probe_binaries` in this process (``trace``: where the FMI call in progress is noted;
    ``checked``: :func:`check_system` found no problems already)."""
    from .execution import Execution, FmuCallError
    from .master import master_order

    model = resolve(system)
    problems = [] if checked else check_system(system)
    if problems:
        return problems
    order = master_order(list(system.components), system.order)
    execution = Execution(model, order, trace)
    stop = system.stop_time if system.stop_time is not None and system.stop_time > system.start_time else None
    failed = True
    try:
        execution.instantiate(system.start_time, stop, model.start_values())
        execution.initialize(system.start_time)
        failed = False
    except FmuCallError as e:
        msgs = execution.messages_of(e.component, last=2)
        return [f"{system.ssd_file}: Component {e.component}: {e.call} fails: {e.cause}"
                + "".join(f"; {m}" for m in msgs)]
    except SspError as e:
        return e.problems
    finally:
        execution.close(terminate=not failed)
    return []


def validate_fmu_file(path: Path) -> list[str]:
    """Problems of a single FMU, via ``fmpy.validation.validate_fmu``, prefixed with the file name."""
    from fmpy.validation import validate_fmu

    return [f"{path.name}: {p}" for p in validate_fmu(str(path))]


def examine(path: Any, probe: bool = True, system_file: Optional[str] = None) -> tuple[list[str], bool]:
    """``(problems, readable)`` of an ``.ssp``/``.ssd`` system or a single ``.fmu``.

    ``readable`` is False when the input cannot be used at all (missing file, not a zip archive,
    malformed XML, DOCTYPE, schema violation of the .ssd); the problems then say why.  ``probe``:
    also load and initialise every FMU binary (:func:`probe_binaries`) when the system is otherwise
    valid.  ``system_file``: the .ssd inside an archive or folder (default SystemStructure.ssd)."""
    problems, readable, system = examine_open(path, probe, system_file)
    if system is not None:
        system.close()
    return problems, readable


def examine_open(path: Any, probe: bool = True, system_file: Optional[str] = None
                 ) -> tuple[list[str], bool, Optional[System]]:
    """:func:`examine`, and the system opened on the way when it has no problems (what
    :func:`orchestrator.load` would return; the caller closes it), else None."""
    import zipfile

    path = Path(path)
    if path.suffix.lower() == ".fmu":
        if not path.is_file():
            return [f"{path}: file not found"], False, None
        if not zipfile.is_zipfile(path):
            return [f"{path.name}: not a valid zip archive"], False, None
        return validate_fmu_file(path), True, None
    try:
        system = open_system(path, system_file)
    except SspError as e:
        return e.problems, False, None
    try:
        problems = check_system(system)
        if not problems and probe:
            problems = probe_binaries(system)
    except BaseException:
        system.close()
        raise
    if problems:
        system.close()
        return problems, True, None
    return problems, True, system


def validate_path(path: Any, probe: bool = True, system_file: Optional[str] = None) -> list[str]:
    """Problems of an ``.ssp``/``.ssd`` system or a single ``.fmu`` (empty list when valid); see :func:`examine`."""
    return examine(path, probe, system_file)[0]
