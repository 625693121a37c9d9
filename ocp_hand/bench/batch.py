"""Bench block ``batch``: grasps a second through ``ocp-hand batch``'s executors.

1,000 synthetic five-finger grasps (the power grasp with glove noise: 1 s, key frames
every 80 ms, 24 fps out), files in and out, through 1 and 2 local worker processes and
Dask with 2 workers, in the same run: a LocalCluster the batch starts (``--dask-local 2``,
its start-up of about 1.5 s in the time) and one already running (``--scheduler``, as a
cluster that is there is used: the Dask target is judged on this one); and every CyberGlove
repetition (four fingers, ``ocp``) with 2 local workers, when the data is there.
"""

from __future__ import annotations

import importlib.util
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..batch import Executor, expand_inputs, run_batch
from ..keyframes import write_keyframes
from ..synth import BUILTIN_PROBLEMS, builtin_problem, glove_noise

GRASPS = 1000
TARGETS = {"grasps_per_s_2_workers": 300.0, "scaling_1_to_2": 0.85, "dask_within": 0.20}
CYBERGLOVE_TARGET_S = 10.0


def bench_batch(ctx: Any) -> dict[str, Any]:
    """Grasps a second by executor (see the module docstring)."""
    problem, kf = builtin_problem("full_hand_power_grasp")
    text, _ = BUILTIN_PROBLEMS["full_hand_power_grasp"]
    rng = np.random.default_rng(0)
    rows: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "in").mkdir()
        for i in range(GRASPS):
            write_keyframes(glove_noise(kf, problem.hand, rng), d / "in" / f"grasp{i:04d}.csv")
        (d / "hand.toml").write_text(text)
        inputs = expand_inputs([str(d / "in")], "")

        def on(ex: Executor) -> Callable[[Path], dict[str, Any]]:
            return lambda out: run_batch(d / "hand.toml", inputs, out, "ocp", ex)

        runs: list[tuple[str, Callable[[Path], dict[str, Any]]]] = [
            ("local, 1 worker", on(Executor("local", 1))),
            ("local, 2 workers", on(Executor("local", 2))),
        ]
        if importlib.util.find_spec("distributed") is not None:
            runs.append(("dask LocalCluster, 2 workers", on(Executor("dask", 2))))
            runs.append(
                (
                    "dask, running cluster of 2 workers",
                    lambda out: _on_running_cluster(d / "hand.toml", inputs, out),
                )
            )
        for k, (label, run) in enumerate(runs):
            s = run(d / f"out{k}")
            rows[label] = {
                "done": s["done"],
                "failed": s["failed"],
                "wall_s": s["wall_s"],
                "grasps_per_s": s["inputs_per_s"],
            }
        cg = None
        if (ctx.data_dir / "X_R2G_SUBJECTbyOBJECT_raw.mat").exists():
            cg_text = (
                'name = "cyberglove_all"\n[hand]\nfingers = ["index", "middle", "ring", '
                '"little"]\nlengths = "anthropometric"\nhand_length_mm = 189.0\n'
                "fixed_deg = { cmc = 45.0 }\n[bounds_deg]\ncmc = [45.0, 45.0]\n"
                "mcp = [-90.0, 150.0]\npip = [-40.0, 130.0]\ndip = [-20.0, 75.0]\n"
            )
            (d / "cg.toml").write_text(cg_text)
            reps = expand_inputs(["cyberglove:all"], str(ctx.data_dir))
            s = run_batch(d / "cg.toml", reps, d / "cg_out", "ocp", Executor("local", 2))
            cg = {
                "repetitions": len(reps),
                "done": s["done"],
                "failed": s["failed"],
                "wall_s": s["wall_s"],
            }
    one = rows["local, 1 worker"]["grasps_per_s"]
    two = rows["local, 2 workers"]["grasps_per_s"]
    scaling = two / (2 * one) if one else float("nan")
    targets: dict[str, Any] = {
        "grasps_per_s_2_workers": {
            "target": TARGETS["grasps_per_s_2_workers"],
            "measured": two,
            "met": two >= TARGETS["grasps_per_s_2_workers"],
        },
        "scaling_1_to_2": {
            "target": TARGETS["scaling_1_to_2"],
            "measured": scaling,
            "met": scaling >= TARGETS["scaling_1_to_2"],
        },
    }
    if "dask, running cluster of 2 workers" in rows:
        dask_rate = rows["dask, running cluster of 2 workers"]["grasps_per_s"]
        rel = abs(dask_rate - two) / two if two else float("nan")
        targets["dask_within_20pct_of_local"] = {"target": 0.2, "measured": rel, "met": rel <= 0.2}
    if cg is not None:
        targets["cyberglove_all_2_workers_s"] = {
            "target": CYBERGLOVE_TARGET_S,
            "measured": cg["wall_s"],
            "met": cg["wall_s"] <= CYBERGLOVE_TARGET_S and not cg["failed"],
        }
    return {
        "grasps": GRASPS,
        "method": "ocp",
        "targets": targets,
        "results": rows,
        "cyberglove_all": cg,
    }


def _on_running_cluster(problem: Path, inputs: list[Any], out: Path) -> dict[str, Any]:
    """The batch on a LocalCluster started (and its workers' imports done) beforehand, as
    ``--scheduler`` uses a cluster that is there."""
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(_import_solver)
        return run_batch(
            problem, inputs, out, "ocp", Executor("dask", 2, cluster.scheduler_address)
        )


def _import_solver() -> None:
    """What a worker imports for its first solve (run on every worker before timing; this
    module, unpickled there, has brought in the batch)."""
    import ocp_hand.ocp.kernel  # noqa: F401
