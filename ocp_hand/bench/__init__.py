"""Benchmark harness: ``ocp-hand bench`` writes JSON under reports/bench/.

Every timing block measures its methods in the same process, one after the
other, and reports ratios against a baseline measured in that same run, since
absolute times on shared machines are noisy. No test asserts a time.

Blocks:

``ik_paper``      every IK method in the paper pipeline (linear interpolation of the
                  fingertip) on the paper problem: time per frame and per grasp,
                  iterations, residuals, statuses, ratio to ``linear+sd``.
``ocp_paper``     OCP warm/cold solve times vs ``linear+sd`` and
                  ``linear+nlopt-slsqp`` on the paper grasp.
``ocp_full_hand`` five fingers at 120 fps, OCP median warm solve.
``real_data``     CyberGlove repetitions: joint and fingertip RMS errors per method.
``cli_startup``   whole-process start-up of the CLI against ``python -c pass``.
``cli_solve``     the main job as whole processes: solve, report and batch.
``glove``         glove decoding throughput and a 60 s log replayed to key frames.
``live``          the live loop across three processes: latency, jitter, losses.
``batch``         grasps a second through the batch's executors.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, json_text, os_error
from .._versions import package_versions
from ..errors import InputError, OcpHandError
from ..keyframes import KeyFrames
from ..problem import Problem, load_problem
from ..registry import BASELINE, RECOMMENDED, Registry
from ..sources import load_keyframes
from ..synth import BUILTIN_PROBLEMS, builtin_problem

Block = Callable[["BenchContext"], dict[str, Any]]

BLOCKS: Registry[Block] = Registry("bench block", hint="see `ocp-hand bench --list`")
"""Benchmark blocks by name, imported from :mod:`ocp_hand.bench.blocks` when one runs."""
BLOCKS.add(
    "ik_paper",
    "every IK method in the linear+<ik> pipeline on the paper problem",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ik_paper",
)
BLOCKS.add(
    "ocp_paper",
    "OCP on the paper problem: fast and IPOPT on one formulation, linear+sd, SLSQP",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_paper",
)
BLOCKS.add(
    "ocp_full_hand",
    "OCP on all five fingers, 1 s at 120 fps: fast against IPOPT, same run",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_full_hand",
)
BLOCKS.add(
    "ocp_3d",
    "OCP on the whole hand in 3D, five fingers, 1 s at 120 fps: fast against IPOPT, window",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_3d",
)
BLOCKS.add(
    "ocp_long",
    "OCP on four fingers of the longest CyberGlove repetition, out at 24 and 1000 fps",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_long",
)
BLOCKS.add(
    "ocp_window",
    "OCP sliding window: 1 s, five fingers, a key frame every 80 ms, 120 fps out",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_window",
)
BLOCKS.add(
    "ocp_touches_off",
    "the OCP blocks' speed targets again with exact_touches off (what the default's costs)",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_ocp_touches_off",
)
BLOCKS.add(
    "real_data",
    "CyberGlove repetitions: joint and fingertip RMS between 80 ms key frames",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_real_data",
)
BLOCKS.add(
    "real_data_3d",
    "every CyberGlove repetition on the 3D hand: each joint channel's RMS, OCP vs joint-pchip",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_real_data_3d",
)
BLOCKS.add(
    "ocp_object",
    "the OCP grasping an object (handrail, ball): time against no object, penetration, contacts",
    RECOMMENDED,
    "ocp_hand.bench.objects:bench_ocp_object",
)
BLOCKS.add(
    "repair",
    "a lost finger filled in from the others, leave-one-subject-out on the CyberGlove data",
    RECOMMENDED,
    "ocp_hand.bench.repair:bench_repair",
)
BLOCKS.add(
    "export",
    "the CyberGlove full-hand trajectory in 3D at 120 fps in every motion format: time, size",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_export",
)
BLOCKS.add(
    "cli_startup",
    "whole-process time of ocp-hand --help and methods vs python -c pass",
    RECOMMENDED,
    "ocp_hand.bench.blocks:bench_cli_startup",
)
BLOCKS.add(
    "cli_solve",
    "the main job as whole processes: solve (paper, five fingers, CyberGlove at 1000 fps), "
    "report, batch of 1,000",
    RECOMMENDED,
    "ocp_hand.bench.cli_solve:bench_cli_solve",
)
BLOCKS.add(
    "glove",
    "glove decoding: frames a second (CRC, counters, order) and a 60 s log to key frames",
    RECOMMENDED,
    "ocp_hand.bench.glove:bench_glove",
)
BLOCKS.add(
    "live",
    "glove simulator, live loop, rig simulator: three processes, 30 s, five fingers, 100 Hz",
    RECOMMENDED,
    "ocp_hand.bench.live:bench_live",
)
BLOCKS.add(
    "batch",
    "1,000 five-finger grasps through 1 and 2 local workers and a Dask LocalCluster",
    RECOMMENDED,
    "ocp_hand.bench.batch:bench_batch",
)
BLOCKS.add(
    "real_sweep",
    "OCP weights and key-frame modes on every 10th CyberGlove repetition",
    BASELINE,
    "ocp_hand.bench.blocks:bench_real_sweep",
)

DEFAULT_OUT = Path("reports/bench")
"""Where results go by default, relative to the working directory."""
DEFAULT_PROBLEMS = Path("problems")
"""Where problems are looked for by default, relative to the working directory."""
DEFAULT_DATA = Path("../shared/data/cyberglove-reach-to-grasp")
"""Where the CyberGlove data is looked for by default, relative to the working directory."""


@dataclass(frozen=True)
class BenchContext:
    """What every block gets: where problems and data are, and how often to repeat.

    Attributes
    ----------
    problems_dir : Path or None
        Directory of problem files; None: the built-in synthetic problems
        (:data:`ocp_hand.synth.BUILTIN_PROBLEMS`), the same as the shipped files.
    data_dir : Path
        The CyberGlove data directory (blocks that need it say ``skipped`` without it).
    repeats : int
        Timed repeats per measurement.
    exact_touches : bool or None
        The problems' OCP option ``exact_touches`` set to this (block ``ocp_touches_off``);
        None: as the problems say.
    """

    problems_dir: Path | None
    data_dir: Path
    repeats: int = 3
    exact_touches: bool | None = None

    def problem(self, name: str) -> tuple[Problem, KeyFrames, str]:
        """A problem, its key frames, and where they came from."""
        if self.problems_dir is not None:
            path = self.problems_dir / f"{name}.toml"
            problem = self.tuned(load_problem(path))
            return problem, load_keyframes(problem), str(path)
        if name not in BUILTIN_PROBLEMS:
            raise InputError(f"bench: problem {name!r} needs --problems DIR (it is not built in)")
        problem, kf = builtin_problem(name)
        return self.tuned(problem), kf, f"built-in {name} (ocp_hand.synth)"

    def tuned(self, problem: Problem) -> Problem:
        """``problem`` with this context's OCP options set."""
        if self.exact_touches is None:
            return problem
        return replace(problem, ocp=replace(problem.ocp, exact_touches=self.exact_touches))


def resolve_problems_dir(given: str | os.PathLike[str] | None) -> Path | None:
    """``--problems`` if given (it must exist), else ./problems if present, else None."""
    if given is not None:
        p = Path(given)
        if not p.is_dir():
            raise InputError(f"{p}: --problems directory does not exist")
        return p
    return DEFAULT_PROBLEMS if (DEFAULT_PROBLEMS / "paper_single_finger.toml").exists() else None


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "versions": package_versions(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


@dataclass(frozen=True)
class BenchRun:
    """What :func:`run_bench` did."""

    written: dict[str, Path]
    """Each block run, and the JSON file it wrote."""
    skipped: dict[str, str]
    """Each block that could not run here (its inputs are missing), and why: nothing of
    it was written, so an earlier result stays."""


def run_bench(
    blocks: list[str] | None,
    out_dir: Path,
    ctx: BenchContext,
) -> BenchRun:
    """Run benchmark blocks and write one JSON file each into ``out_dir``.

    A block that fails is written as ``{"failed": reason}`` and the others still run; a
    block whose inputs are missing (it returns ``{"skipped": why}``) writes nothing.
    """
    names = blocks or list(BLOCKS.names())
    for n in names:
        BLOCKS.entry(n)  # unknown names first, before any work
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(out_dir, "cannot create", exc) from None
    written, skipped = {}, {}
    for n in names:
        t0 = time.perf_counter()
        try:
            result = BLOCKS.get(n)(ctx)
        except OcpHandError as exc:
            result = {"failed": str(exc)}
        if "skipped" in result:
            skipped[n] = str(result["skipped"])
            continue
        doc = {"block": n, "machine": machine(), "elapsed_s": time.perf_counter() - t0, **result}
        path = out_dir / f"{n}.json"
        atomic_write_text(path, json_text(doc))
        written[n] = path
    return BenchRun(written, skipped)


def _met(target: object) -> bool:
    """A target's verdict: ``True``/``False``, or a table with ``met``."""
    if isinstance(target, dict):
        return bool(target.get("met", True))
    return target is not False


def missed_targets(out_dir: Path, names: list[str] | None = None) -> list[str]:
    """Every target not met in the results in ``out_dir`` (of ``names``, default all):
    ``block: target`` (a ``targets`` table's false entries, at any depth of a result)."""
    missed: list[str] = []

    def walk(block: str, doc: object) -> None:
        if isinstance(doc, dict):
            for k, v in doc.items():
                if k == "targets" and isinstance(v, dict):
                    missed.extend(f"{block}: {t}" for t, ok in v.items() if not _met(ok))
                else:
                    walk(block, v)
        elif isinstance(doc, list):
            for v in doc:
                walk(block, v)

    for path in sorted(out_dir.glob("*.json")):
        if names is None or path.stem in names:
            walk(path.stem, json.loads(path.read_text()))
    return missed
