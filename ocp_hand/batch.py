"""Many inputs, one trajectory each: local worker processes, or a Dask cluster.

``ocp-hand batch PROBLEM INPUTS... -o OUT_DIR`` takes key-frame files (CSV, JSON), glove
CAN logs, directories and globs of them, and ``cyberglove:all`` (every repetition of the
CyberGlove data), and writes ``OUT_DIR/<input name>.csv`` (or ``--format json``) for each.

* **Executors**: local processes (``concurrent.futures.ProcessPoolExecutor``) by default;
  ``--scheduler tcp://HOST:PORT`` sends the same work to a Dask cluster
  (``dask.distributed.Client``), ``--dask-local N`` starts a ``LocalCluster``; Dask gets the
  inputs in chunks (about eight a worker), so its cost per task does not show. Every input
  is solved cold: a warm start from whichever input a worker happened to solve before
  would make the result depend on the scheduling, and the outputs are the same bytes
  whichever executor ran them. Each worker process keeps what a problem shape builds
  (the trajectory optimisation's CasADi functions) for the inputs after the first.
* **Resumable and atomic**: each output is written to a temporary file and renamed, and
  beside it ``<name>.record.json`` holds the input's hash, the problem's, the method and
  the package version; a rerun skips every input whose record matches. A bad input is
  reported and the others go on. After Ctrl-C no temporary file is left (the run sweeps
  them, and so does the next one) and a rerun finishes the rest.
* **Summary**: ``OUT_DIR/batch_summary.json`` and a table on stderr (done, skipped, failed
  with its one-line reason, time per input, frame statuses). Exit status 0 when every
  input succeeded, 1 when some failed, 2 for bad arguments.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import time
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from ._io import TEMP_SUFFIX, OutputLock, atomic_write_text, json_text, os_error, read_bytes
from ._versions import ocp_hand_version
from .canbus.logs import LOG_SUFFIXES, is_can_log
from .errors import InputError, OcpHandError
from .keyframes import KeyFrames
from .methods import REGISTRY as METHODS
from .methods import solve
from .ocp.warmup import kernel_cache_state, prepare_kernel, uses_kernel
from .problem import Problem, parse_problem
from .sources import load_keyframes
from .sources.cyberglove import load_repetitions
from .trajectory import FORMATS, write_trajectory

KEYFRAME_SUFFIXES = (".csv", ".json")
INPUT_SUFFIXES = tuple(dict.fromkeys((*KEYFRAME_SUFFIXES, *LOG_SUFFIXES)))
SUMMARY = "batch_summary.json"
RECORD_SUFFIX = ".record.json"


@dataclass(frozen=True)
class BatchInput:
    """One input: where its key frames come from and what its output is called."""

    name: str
    kind: str
    """``file`` (a key-frame file), ``can_log``, or ``cyberglove``."""
    path: str
    """The file, or for ``cyberglove`` the data directory."""
    label: str = ""
    """The repetition (``s1-scissors-r1``) for ``cyberglove``."""


@dataclass
class Outcome:
    """What happened to one input."""

    name: str
    status: str
    """``done``, ``skipped`` or ``failed``."""
    seconds: float = 0.0
    error: str = ""
    frame_statuses: dict[str, int] = field(default_factory=dict)
    result: str = ""
    """The trajectory's status (``converged``, ``degraded``) when done."""


def expand_inputs(items: Iterable[str], cyberglove_dir: str) -> list[BatchInput]:
    """Inputs from files, directories, globs and ``cyberglove:all``, in a stable order.

    Raises
    ------
    InputError
        An input that matches nothing, or two inputs with the same output name.
    """
    out: list[BatchInput] = []
    for item in items:
        if item == "cyberglove:all":
            for rep in load_repetitions(cyberglove_dir):
                out.append(BatchInput(rep.label, "cyberglove", cyberglove_dir, rep.label))
            continue
        p = Path(item)
        if p.is_dir():
            paths = sorted(
                q for q in p.iterdir() if q.suffix.lower() in INPUT_SUFFIXES and q.is_file()
            )
        elif any(c in item for c in "*?["):
            paths = sorted(Path(g) for g in glob.glob(item) if Path(g).is_file())
        elif p.is_file():
            paths = [p]
        else:
            raise InputError(f"{item}: no such file, directory or glob match")
        if not paths:
            raise InputError(f"{item}: holds no key-frame file or CAN log")
        for q in paths:
            kind = "can_log" if is_can_log(q) else "file"
            out.append(BatchInput(q.stem, kind, str(q)))
    names: dict[str, str] = {}
    for b in out:
        if b.name in names and names[b.name] != b.path + b.label:
            raise InputError(
                f"inputs {names[b.name]!r} and {b.path + b.label!r} would both write {b.name!r}"
            )
        names[b.name] = b.path + b.label
    return list({b.name: b for b in out}.values())


def input_hash(inp: BatchInput) -> str:
    """SHA-256 of the input's bytes (for a repetition: its label and the data files')."""
    h = hashlib.sha256()
    if inp.kind == "cyberglove":
        h.update(inp.label.encode())
        for f in sorted(Path(inp.path).glob("*.mat")):
            st = f.stat()
            h.update(f"{f.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    else:
        h.update(read_bytes(inp.path, "input"))
    return h.hexdigest()


@lru_cache(maxsize=8)
def _problem(text: str, source: str) -> Problem:
    """The problem, parsed once per worker process. The OCP's ``kernel = "auto"`` becomes
    the compiled kernel when numba is installed (else numpy) for every input alike, so
    that no input's bytes depend on which worker solved it first."""
    problem = parse_problem(text, source, Path(source).parent)
    if problem.ocp.kernel == "auto":
        problem = replace(problem, ocp=replace(problem.ocp, kernel="numba"))
    return problem


def _keyframes(problem: Problem, inp: BatchInput) -> KeyFrames:
    if inp.kind != "cyberglove":  # a key-frame file or a glove log, as `solve --keyframes`
        return load_keyframes(problem, inp.path)
    reps = {r.label: r for r in load_repetitions(inp.path)}
    cmc = problem.hand.fingers[0].cmc_deg
    return reps[inp.label].keyframes(0.08, problem.hand.names, cmc_deg=cmc)


def process_one(
    problem_text: str,
    problem_source: str,
    inp: BatchInput,
    method: str,
    out_dir: str,
    suffix: str,
    record: dict[str, str],
) -> Outcome:
    """Solve one input and write its output and record (in a worker process)."""
    t0 = time.perf_counter()
    try:
        problem = _problem(problem_text, problem_source)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the result carries them
            traj = solve(problem, _keyframes(problem, inp), method)
        out = Path(out_dir) / f"{inp.name}{suffix}"
        # no fsync per file (it cost 2.4 ms a grasp here): the record holds the output's
        # hash, a rerun checks it, and the run syncs once at the end
        data = write_trajectory(traj, out, durable=False)
        r = traj.result
        doc = {
            **record,
            "output_sha256": hashlib.sha256(data).hexdigest(),
            "status": r.status,
            "frame_statuses": r.statuses,
        }
        atomic_write_text(
            Path(out_dir) / f"{inp.name}{RECORD_SUFFIX}", json_text(doc), durable=False
        )
        return Outcome(inp.name, "done", time.perf_counter() - t0, "", r.statuses, r.status)
    except OcpHandError as exc:
        return Outcome(inp.name, "failed", time.perf_counter() - t0, str(exc).splitlines()[0])


def process_many(tasks: list[tuple[Any, ...]]) -> list[Outcome]:
    """:func:`process_one` over a chunk of inputs (one Dask task: less scheduling per input)."""
    return [process_one(*t) for t in tasks]


def _chunks(
    tasks: list[tuple[Any, ...]], workers: int, per_worker: int = 8
) -> list[list[tuple[Any, ...]]]:
    """About ``per_worker`` chunks per worker: few enough tasks that the scheduler's cost
    per task does not show, enough that the workers stay busy to the end."""
    size = max(1, len(tasks) // (per_worker * max(workers, 1)))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


def _is_current(out_dir: Path, inp: BatchInput, suffix: str, record: dict[str, str]) -> bool:
    """Whether the input's output is there, whole, and made as ``record`` says."""
    rec = out_dir / f"{inp.name}{RECORD_SUFFIX}"
    out = out_dir / f"{inp.name}{suffix}"
    try:
        doc = json.loads(rec.read_text())
        digest = hashlib.sha256(out.read_bytes()).hexdigest()
    except (OSError, ValueError):
        return False
    return doc.get("output_sha256") == digest and all(doc.get(k) == v for k, v in record.items())


def sweep_temporaries(out_dir: Path) -> int:
    """Remove temporary files an interrupted run left (``.<name>.*.tmp<suffix>``); how many."""
    n = 0
    for p in out_dir.glob(f".*{TEMP_SUFFIX}*"):
        try:
            p.unlink()
            n += 1
        except OSError:
            pass
    return n


@dataclass(frozen=True)
class Executor:
    """Where the work runs: ``local`` processes, or Dask (an address, or a LocalCluster)."""

    kind: str = "local"
    workers: int = 2
    address: str | None = None


def _run_local(
    tasks: list[tuple[Any, ...]], workers: int, on_done: Callable[[Outcome], None]
) -> None:
    """The tasks on a local process pool, in chunks (:func:`_chunks`: a future per input
    cost the parent more than a solve, measured), each outcome reported as it comes."""
    with ProcessPoolExecutor(max_workers=workers) as pool:
        chunks = _chunks(tasks, workers, per_worker=32)
        pending = [pool.submit(process_many, chunk) for chunk in chunks]
        try:
            for f in as_completed(pending):
                for o in f.result():
                    on_done(o)
        except BaseException:
            for f in pending:
                f.cancel()
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _run_dask(
    tasks: list[tuple[Any, ...]], ex: Executor, on_done: Callable[[Outcome], None]
) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed  # optional extra
    except ImportError:
        raise InputError(
            "the Dask executor needs the dask extra: pip install 'ocp-hand[dask]'"
        ) from None
    cluster = None
    try:
        if ex.address is not None:
            client = Client(ex.address, timeout=10)
        else:
            cluster = LocalCluster(
                n_workers=ex.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                host="127.0.0.1",
            )
            client = Client(cluster)
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler {ex.address}: {exc}") from None
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})) or ex.workers)
        chunks = _chunks(tasks, workers, per_worker=32)
        futures = [client.submit(process_many, c, pure=False) for c in chunks]
        for fut in as_completed(futures):
            for outcome in fut.result():
                on_done(outcome)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_batch(
    problem_path: str | os.PathLike[str],
    inputs: list[BatchInput],
    out_dir: str | os.PathLike[str],
    method: str | None = None,
    executor: Executor = Executor(),
    fmt: str = "csv",
    progress: Callable[[Outcome], None] | None = None,
    announce: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every input not already done; the summary (also written to ``SUMMARY``).

    When the workers will run the compiled kernel and numba's cache lacks it, it is compiled
    here first, once (``announce`` gets its progress lines), not by every worker alone."""
    source = str(problem_path)
    text = read_bytes(problem_path, "problem file").decode("utf-8", errors="replace")
    problem = _problem(text, source)
    method = method or problem.default_method
    METHODS.entry(method)  # an unknown method is one error up front, not one per input
    suffix = FORMATS.get(fmt).suffix  # an unknown name is one line with the known ones
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: -o must name a directory; it is not one")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(out, "cannot create", exc) from None
    # one batch a directory at a time: a second is refused, not mixed into the first's
    with OutputLock(out / "batch", "ocp-hand batch"):
        return _run_batch_locked(
            problem, source, text, inputs, out, method, executor, suffix, progress, announce
        )


def _run_batch_locked(
    problem: Problem,
    source: str,
    text: str,
    inputs: list[BatchInput],
    out: Path,
    method: str,
    executor: Executor,
    suffix: str,
    progress: Callable[[Outcome], None] | None,
    announce: Callable[[str], None] | None,
) -> dict[str, Any]:
    """:func:`run_batch` once its output directory is locked."""
    sweep_temporaries(out)
    problem_hash = hashlib.sha256(text.encode()).hexdigest()
    outcomes: list[Outcome] = []
    tasks = []
    for inp in inputs:
        record = {
            "input": inp.path if inp.kind != "cyberglove" else f"cyberglove:{inp.label}",
            "input_sha256": input_hash(inp)
            if inp.kind == "cyberglove" or Path(inp.path).exists()
            else "",
            "problem_sha256": problem_hash,
            "method": method,
            "version": ocp_hand_version(),
        }
        if _is_current(out, inp, suffix, record):
            outcomes.append(Outcome(inp.name, "skipped"))
            if progress:
                progress(outcomes[-1])
            continue
        tasks.append((text, source, inp, method, str(out), suffix, record))

    def done(o: Outcome) -> None:
        outcomes.append(o)
        if progress:
            progress(o)

    t0 = time.perf_counter()
    if tasks and METHODS.entry(method).family == "ocp" and uses_kernel(problem.ocp):
        if kernel_cache_state()[0] is not True:  # one compile here, not one in each worker
            prepare_kernel(announce)
    try:
        if executor.kind == "local":
            if tasks:
                _run_local(tasks, executor.workers, done)
        else:
            _run_dask(tasks, executor, done)
    finally:
        sweep_temporaries(out)
        if hasattr(os, "sync"):
            os.sync()  # the outputs on disk, once for the run (they are written without fsync)
    wall = time.perf_counter() - t0
    counts = {s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed")}
    summary = {
        "problem": source,
        "method": method,
        "executor": asdict(executor),
        "inputs": len(inputs),
        **counts,
        "wall_s": wall,
        "inputs_per_s": counts["done"] / wall if wall > 0 and counts["done"] else 0.0,
        "outcomes": [asdict(o) for o in sorted(outcomes, key=lambda o: o.name)],
    }
    atomic_write_text(out / SUMMARY, json_text(summary))
    return summary


def summary_table(summary: dict[str, Any], width: int = 40) -> str:
    """The summary as a table for stderr: one row per input that did not simply succeed,
    then the counts."""
    rows = [o for o in summary["outcomes"] if o["status"] == "failed" or o["result"] == "degraded"]
    lines = []
    if rows:
        lines.append(f"{'input':{width}s} {'status':8s} {'time [s]':>8s}  detail")
        for o in rows:
            detail = o["error"] or ", ".join(f"{k} {n}" for k, n in o["frame_statuses"].items())
            lines.append(
                f"{o['name'][:width]:{width}s} {o['status']:8s} {o['seconds']:8.3f}  {detail}"
            )
    times = [o["seconds"] for o in summary["outcomes"] if o["status"] == "done"]
    mean = sum(times) / len(times) if times else 0.0
    lines.append(
        f"batch: {summary['inputs']} inputs: done {summary['done']}, skipped {summary['skipped']}, "
        f"failed {summary['failed']}; {summary['wall_s']:.1f} s, {summary['inputs_per_s']:.1f} "
        f"inputs/s, {mean * 1e3:.0f} ms per input"
    )
    return "\n".join(lines)


__all__ = [
    "BatchInput",
    "Executor",
    "Outcome",
    "expand_inputs",
    "input_hash",
    "process_one",
    "run_batch",
    "summary_table",
    "sweep_temporaries",
]
