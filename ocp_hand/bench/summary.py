"""Markdown tables of the benchmark JSON files (``ocp-hand bench --summary``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

Loader = Callable[[str], "dict[str, Any] | None"]


def _targets(doc: dict[str, Any]) -> str:
    return ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in doc["targets"].items())


def _ik_paper(load: Loader) -> list[str]:
    """The ``ik_paper`` table(s)."""
    lines: list[str] = []
    ik_doc = load("ik_paper")
    if ik_doc:
        lines += [
            "**IK pipelines on the paper problem** (`ik_paper`: `linear+<ik>`, 23 solved "
            "frames per grasp; roughness = largest second difference of a joint angle "
            "between 24 fps frames)",
            "",
            "| pipeline | start | per grasp [ms] | per frame [ms] | median iterations | "
            "max tip error [mm] | roughness [deg] | frame statuses |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in ik_doc["results"].values():
            st = ", ".join(f"{a} {b}" for a, b in r["statuses"].items())
            lines.append(
                f"| {r['method']} | {r['start']} | {r['grasp_time_s'] * 1e3:.1f} | "
                f"{r['time_per_frame_s'] * 1e3:.2f} | {r['iterations_median']:.0f} | "
                f"{r['residual_mm_max']:.1e} | {r['roughness_deg']:.1f} | {st} |"
            )
        lines.append("")
    return lines


def _ocp_paper_full_hand(load: Loader) -> list[str]:
    """The ``ocp_paper_full_hand`` table(s)."""
    lines: list[str] = []
    for name, title in (
        ("ocp_paper", "OCP on the paper problem (`ocp_paper`)"),
        ("ocp_full_hand", "OCP, five fingers, 1 s, sampled at 120 fps (`ocp_full_hand`)"),
    ):
        doc = load(name)
        if not doc or "fast" not in doc:
            continue
        lines += [
            f"**{title}**; targets: {_targets(doc)}",
            "",
            "| solver | unknowns | cold median [ms] | cold p90 | warm median [ms] | warm p90 "
            "| fallbacks | max key-frame error [mm] | max bound violation, dense [deg] |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for label in ("fast", "ipopt"):
            r = doc[label]
            lines.append(
                f"| {r['solver']} | {r['variables']} | {r['cold_s']['median'] * 1e3:.2f} | "
                f"{r['cold_s']['p90'] * 1e3:.2f} | {r['warm_s']['median'] * 1e3:.2f} | "
                f"{r['warm_s']['p90'] * 1e3:.2f} | {r['fallbacks_to_ipopt']} | "
                f"{r['max_keyframe_error_mm']:.1e} | {r['max_bound_violation_deg_dense']:.1e} |"
            )
        f = doc["figures"]
        lines += [
            "",
            f"Same run: the fast solver {f['speedup_warm_vs_ipopt']:.1f}x IPOPT warm; its "
            f"objective minus IPOPT's, relative, at most "
            f"{f['objective_fast_minus_ipopt_relative_max']:.1e}"
            + (
                f"; `linear+sd` {doc['baselines']['linear+sd']['grasp_time_s']:.2f} s per grasp "
                f"({f['speedup_warm_vs_linear_sd']:.0f}x the warm OCP), `linear+nlopt-slsqp` "
                f"{doc['baselines']['linear+nlopt-slsqp']['grasp_time_s'] * 1e3:.1f} ms"
                if "baselines" in doc
                else ""
            )
            + "."
            + (
                f" Warm solves run one after the other; each right after a cold solve of "
                f"another solver object (cold caches): median "
                f"{doc['fast']['warm_after_a_cold_solve_s']['median'] * 1e3:.2f} ms."
                if "warm_after_a_cold_solve_s" in doc["fast"]
                else ""
            )
            + (
                f" Cold with key-frame times never seen in the process (everything a shape "
                f"builds): median {doc['fast']['cold_new_shape_s']['median'] * 1e3:.2f} ms."
                if "cold_new_shape_s" in doc["fast"]
                else ""
            ),
            "",
        ]
    return lines


def _ocp_long(load: Loader) -> list[str]:
    """The ``ocp_long`` table(s)."""
    lines: list[str] = []
    long = load("ocp_long")
    if long and "results" in long:
        lines += [
            f"**Long clip** (`ocp_long`: {long['repetition']}, {long['duration_s']:.1f} s, "
            f"{long['keyframes_per_finger']} key frames a finger, four fingers); targets: "
            f"{_targets(long)}",
            "",
            "| output | frames a finger | whole solve() median [ms] | solver median [ms] "
            "| SQP iterations | fallbacks |",
            "|---|---|---|---|---|---|",
        ]
        for k, r in long["results"].items():
            lines.append(
                f"| {k} | {r['frames_per_finger']} | {r['wall_s']['median'] * 1e3:.1f} | "
                f"{r['solve_s']['median'] * 1e3:.1f} | {r['iterations_median']:.0f} | "
                f"{r['fallbacks']} |"
            )
        lines.append("")
        if "streams" in long:
            lines += [
                "The power grasp streamed back and forth (five fingers, 24 fps out, a key frame "
                "every 80 ms, joints on their bounds every pass): in windows past 256 key frames "
                "a finger (the default), and whole.",
                "",
                "| stream | key frames a finger | whole solve() median [s] | s per minute of "
                "clip | fallbacks | largest key-frame error [mm] | bound violation [deg] |",
                "|---|---|---|---|---|---|---|",
            ]
            for k, r in long["streams"].items():
                lines.append(
                    f"| {k} | {r['keyframes_per_finger']} | {r['wall_s']['median']:.2f} | "
                    f"{long['stream_seconds_per_minute'][k]:.2f} | {r['fallbacks']} | "
                    f"{r['keyframe_error_mm']:.1e} | {r['bound_violation_deg']:.1e} |"
                )
            lines.append("")
    return lines


def _ocp_window(load: Loader) -> list[str]:
    """The ``ocp_window`` table(s)."""
    lines: list[str] = []
    win = load("ocp_window")
    if win and "per_keyframe_s" in win:
        w = win["per_keyframe_s"]
        other = win.get("with_problem_options")
        also = ""
        one = win.get("one_thread")
        if one:
            o = one["per_keyframe_s"]
            also += (
                f" On one thread: median {o['median'] * 1e3:.2f} ms, p99 {o['p99'] * 1e3:.2f} ms."
            )
        if other:
            o = other["per_keyframe_s"]
            also += (
                f" With the problem's own `exact_touches = {str(other['exact_touches']).lower()}`"
                f", `threads = {other.get('threads', 1)}`"
                f": median {o['median'] * 1e3:.2f} ms, p99 {o['p99'] * 1e3:.2f} ms."
            )
        lines += [
            f"**Sliding window** (`ocp_window`: 13 key frames, five fingers, {win['stream']}; "
            f"the live loop's `exact_touches = {str(win.get('exact_touches', '?')).lower()}`, "
            f"`threads = {win.get('threads', 1)}`); "
            f"targets: {_targets(win)}: per new key frame median {w['median'] * 1e3:.2f} ms, "
            f"p90 {w['p90'] * 1e3:.2f} ms, p99 {w['p99'] * 1e3:.2f} ms, "
            f"{win['fallbacks_to_ipopt']} fallbacks." + also,
            "",
        ]
    return lines


def _ocp_touches_off(load: Loader) -> list[str]:
    """The ``ocp_touches_off`` table(s)."""
    lines: list[str] = []
    ex = load("ocp_touches_off")
    if ex and "targets" in ex:
        fig = {k: ex.get(k, {}) for k in ("ocp_paper", "ocp_full_hand", "ocp_long", "ocp_window")}
        row = []
        if "figures" in fig["ocp_paper"]:
            row.append(f"paper warm {fig['ocp_paper']['figures']['warm_median_ms']:.2f} ms")
        if "figures" in fig["ocp_full_hand"]:
            row.append(
                f"five fingers warm {fig['ocp_full_hand']['figures']['warm_median_ms']:.2f} ms"
            )
        if "results" in fig["ocp_long"]:
            r = fig["ocp_long"]["results"]
            row.append(
                f"long clip {r['24 fps']['wall_s']['median'] * 1e3:.1f} ms at 24 fps, "
                f"{r['1000 fps']['wall_s']['median'] * 1e3:.1f} ms at 1000 fps"
            )
        if "per_keyframe_s" in fig["ocp_window"]:
            w = fig["ocp_window"]["per_keyframe_s"]
            row.append(f"window median {w['median'] * 1e3:.1f} ms, p99 {w['p99'] * 1e3:.1f} ms")
        missed = [k for k, v in ex["targets"].items() if not v]
        lines += [
            "**With `exact_touches` off** (`ocp_touches_off`: the four OCP blocks again): "
            + "; ".join(row)
            + ". Targets not met without it: "
            + (", ".join(missed) if missed else "none")
            + ".",
            "",
        ]
    return lines


def _real_data(load: Loader) -> list[str]:
    """The ``real_data`` table(s)."""
    lines: list[str] = []
    real = load("real_data")
    if real and "summary" in real:
        lines += [
            f"**Real data** (`real_data`: {real['repetitions']} CyberGlove repetitions, "
            f"key frames every 80 ms, scored at the recorded samples in between; paper "
            f"pipelines on {real['paper_pipelines_on']}); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in real["targets"].items())
            + f"; OCP / best spline = {real['ocp_vs_best_spline_ratio']:.3f}",
            "",
            "| fingers:method | n | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| p90 | max key-frame tip error [mm] | time median [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for k, s in real["summary"].items():
            j, t = s["joint_rms_deg"], s["tip_rms_mm"]
            if not j.get("n"):
                continue
            lines.append(
                f"| {k} | {j['n']} | {j['median']:.3f} | {j['p90']:.3f} | "
                f"{t['median']:.3f} | {t['p90']:.3f} | "
                f"{s['keyframe_tip_error_mm']['max']:.1e} | "
                f"{s['time_s']['median']:.3f} |"
            )
        lines.append("")
    return lines


def _cli_startup(load: Loader) -> list[str]:
    """The ``cli_startup`` table(s)."""
    lines: list[str] = []
    cli = load("cli_startup")
    if cli and "results" in cli:
        lines += [
            f"**CLI start-up** (`cli_startup`: whole processes, median of {cli['runs']}, "
            "interleaved with `python -c pass`); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in cli["targets"].items()),
            "",
            "| command | median [s] | p90 [s] | over `python -c pass` [s] |",
            "|---|---|---|---|",
        ]
        for k, r in cli["results"].items():
            lines.append(
                f"| `{k}` | {r['median_s']:.3f} | {r['p90_s']:.3f} | {r['over_python_s']:.3f} |"
            )
        lines.append("")
    return lines


def _cli_solve(load: Loader) -> list[str]:
    """The ``cli_solve`` table(s)."""
    lines: list[str] = []
    main_job = load("cli_solve")
    if main_job and "results" in main_job:
        rep, bat = main_job["report_paper"], main_job["batch"]
        lines += [
            f"**The main job as whole processes** (`cli_solve`: `ocp-hand ...` as a user runs "
            f"it, median of {main_job['runs']} interleaved with `python -c pass`; report and "
            f"batch median of {rep['runs']}); targets: "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in main_job["targets"].items()),
            "",
            "| command | median [s] | p90 [s] | over `python -c pass` [s] |",
            "|---|---|---|---|",
        ]
        for k, r in main_job["results"].items():
            lines.append(
                f"| `{k}` | {r['median_s']:.3f} | {r['p90_s']:.3f} | {r['over_python_s']:.3f} |"
            )
        lines += [
            f"| `report` on the paper problem, its default methods | {rep['median_s']:.2f} | | |",
            f"| `batch` of {bat['grasps']} five-finger grasps, {bat['workers']} workers "
            f"({bat['grasps_per_s']:.0f} grasps/s) | {bat['median_s']:.2f} | | |",
            "",
        ]
    return lines


def _real_sweep(load: Loader) -> list[str]:
    """The ``real_sweep`` table(s)."""
    lines: list[str] = []
    sweep = load("real_sweep")
    if sweep and "configs" in sweep:
        b = sweep["baseline_joint_linear_joint_rms_deg"]
        lines += [
            f"**OCP defaults on real data** (`real_sweep`: index finger, "
            f"{sweep['repetitions']} repetitions; `joint-linear` on the same: "
            f"{b['median']:.3f} deg median joint RMS)",
            "",
            "| OCP configuration | joint RMS median [deg] | p90 | fingertip RMS median [mm] "
            "| max key-frame tip error [mm] |",
            "|---|---|---|---|---|",
        ]
        for k, c in sweep["configs"].items():
            j, t = c["joint_rms_deg"], c["tip_rms_mm"]
            if j.get("n"):
                lines.append(
                    f"| {k} | {j['median']:.3f} | {j['p90']:.3f} | {t['median']:.3f} | "
                    f"{c['max_keyframe_tip_error_mm']:.1e} |"
                )
        lines.append("")
    return lines


def _glove(load: Loader) -> list[str]:
    """The ``glove`` table(s)."""
    lines: list[str] = []
    glove = load("glove")
    if glove and "results" in glove:
        r = glove["results"]
        t = glove["targets"]["decode_frames_per_s"]
        lines += [
            f"**Glove decoding** (`glove`: a {r['log']['seconds']:g} s five-finger log at "
            f"{r['log']['rate_hz']:g} Hz, {r['log']['frames']} frames, one core); target "
            f">= {t['target']:,.0f} frames/s {'met' if t['met'] else 'NOT met'}",
            "",
            "| measurement | median [s] | frames/s |",
            "|---|---|---|",
            f"| decode, CRC + counters + order checked | {r['decode_clean']['median_s']:.3f} | "
            f"{r['decode_clean']['frames_per_s']:,.0f} |",
            f"| decode, with 5 % drop, 2 % corrupt, 1 % duplicate, 1 % reorder, 200 ms outage | "
            f"{r['decode_with_faults']['median_s']:.3f} | "
            f"{r['decode_with_faults']['frames_per_s']:,.0f} |",
            f"| bare cantools decode of the same frames (baseline) | "
            f"{r['bare_cantools_decode']['median_s']:.3f} | "
            f"{r['bare_cantools_decode']['frames_per_s']:,.0f} |",
            f"| BLF read + decode + key frames every 80 ms "
            f"({r['replay_to_keyframes']['keyframes']} key frames) | "
            f"{r['replay_to_keyframes']['median_s']:.3f} | |",
            "",
        ]
    return lines


def _live(load: Loader) -> list[str]:
    """The ``live`` table(s)."""
    lines: list[str] = []
    live = load("live")
    if live and "live" in live:
        lv, t = live["live"], live["targets"]

        def met(k: str) -> str:
            return "met" if t[k]["met"] else "NOT met"

        tr, idle = live["transport_one_way"], live["idle_10ms_loop_lateness"]
        lines += [
            f"**Live loop** (`live`: {live['processes']}; {live['played_s']:g} s of five-finger "
            f"grasps at 100 Hz, {live['glove_sent']} glove frames); targets: latency p50 <= 1 ms "
            f"{met('latency_p50_ms')}, p99 <= 5 ms {met('latency_p99_ms')}, setpoint jitter "
            f"p99 <= 2 ms {met('setpoint_jitter_p99_ms')}, zero frames lost "
            f"{met('zero_frames_lost')}",
            "",
            "| measurement | p50 [ms] | p90 [ms] | p99 [ms] | max [ms] |",
            "|---|---|---|---|---|",
        ]
        parts = lv.get("latency_parts", {})
        for label, r in (
            ("latency: key frame received -> first setpoint from it on the rig bus", lv["latency"]),
            ("part: received -> taken by the solver worker", parts.get("to_solver")),
            (
                "part: taken -> its reply sent (the solve; a process: its table)",
                parts.get("in_solver"),
            ),
            ("part: reply sent -> back in the live loop", parts.get("from_solver")),
            ("part: back -> setpoint on the rig bus (wait and work)", parts.get("to_bus")),
            ("the round trip: key frame received -> its solution back", lv.get("round_trip")),
            (
                f"solve (sliding window, {live.get('window', 13)} key frames, five fingers)",
                lv["solve"],
            ),
            (
                "setpoint work: the trajectory at its time -> setpoint on the bus",
                lv["setpoint_work"],
            ),
            ("setpoint jitter (sent - due)", lv["setpoint_jitter"]),
        ):
            if not r or not r.get("n"):  # not measured (an older run)
                continue
            lines.append(
                f"| {label} | {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | {r['p99_ms']:.2f} | "
                f"{r['max_ms']:.2f} |"
            )
        lines += [
            f"| transport, one way, loopback multicast between two processes | {tr['p50_ms']:.2f} "
            f"| | {tr['p99_ms']:.2f} | {tr['max_ms']:.2f} |",
            f"| an idle 10 ms sleep loop's lateness, this machine, same run (before) | "
            f"{idle['before']['p50_ms']:.2f} | | {idle['before']['p99_ms']:.2f} | "
            f"{idle['before']['max_ms']:.2f} |",
            f"| the same, after | {idle['after']['p50_ms']:.2f} | | "
            f"{idle['after']['p99_ms']:.2f} | {idle['after']['max_ms']:.2f} |",
            "",
            f"Counters: key frames {lv['keyframes']}, solves {lv['solves']}, deadline misses "
            f"{lv['deadline_misses']}, setpoints {lv['setpoints_sent']}, stale holds "
            f"{lv['stale_holds']}, glove frames lost {lv['glove']['lost']}, dropped "
            f"{lv['glove']['dropped_total']}, setpoint cycles a stall swallowed "
            f"{lv['cycles_skipped']}, setpoints sent early with a new solution "
            f"{lv.get('early_sends', 0)}, ticks held for a solution on its way "
            f"{lv.get('late_holds', 0)} (it came in time: {lv.get('late_sends', 0)})."
            + (
                f" Solver {live.get('solver_in', 'process')}; the same run with the solver "
                f"on a {live['other_solver_in']['solver_in']}: latency p50 "
                f"{live['other_solver_in']['latency']['p50_ms']:.2f} ms, p99 "
                f"{live['other_solver_in']['latency']['p99_ms']:.2f} ms, round trip p50 "
                f"{live['other_solver_in']['round_trip']['p50_ms']:.2f} ms, setpoint jitter p99 "
                f"{live['other_solver_in']['setpoint_jitter']['p99_ms']:.2f} ms."
                if "latency" in live.get("other_solver_in", {})
                else ""
            )
            + (
                f" The solver's fingers on {live.get('solver_threads', 1)} threads; on one: "
                f"latency p50 {live['one_solver_thread']['latency']['p50_ms']:.2f} ms, p99 "
                f"{live['one_solver_thread']['latency']['p99_ms']:.2f} ms, solve p50 "
                f"{live['one_solver_thread']['solve']['p50_ms']:.2f} ms, p99 "
                f"{live['one_solver_thread']['solve']['p99_ms']:.2f} ms."
                if "latency" in live.get("one_solver_thread", {})
                else ""
            )
            + (
                f" Real-time settings of the live process: scheduler "
                f"{live['realtime'].get('scheduler', '?')}, CPU latency request "
                f"{live['realtime'].get('cpu_latency', '?')} (namespace: "
                f"`{live.get('namespace', '?')}`)."
                if live.get("realtime")
                else ""
            ),
            "",
        ]
    return lines


def _batch(load: Loader) -> list[str]:
    """The ``batch`` table(s)."""
    lines: list[str] = []
    batch = load("batch")
    if batch and "results" in batch:
        t = batch["targets"]

        def met_b(k: str) -> str:
            return "met" if k in t and t[k]["met"] else "NOT met" if k in t else "not measured"

        lines += [
            f"**Batch** (`batch`: {batch['grasps']} five-finger grasps, 1 s, key frames every "
            f"80 ms, 24 fps out, `{batch['method']}`, files in and out); targets: >= 300 grasps/s "
            f"with 2 workers {met_b('grasps_per_s_2_workers')}, scaling 1 -> 2 workers >= 0.85 "
            f"{met_b('scaling_1_to_2')}, Dask within 20 % of local "
            f"{met_b('dask_within_20pct_of_local')}, all CyberGlove repetitions in <= 10 s "
            f"{met_b('cyberglove_all_2_workers_s')}",
            "",
            "| executor | grasps | wall [s] | grasps/s |",
            "|---|---|---|---|",
        ]
        for label, r in batch["results"].items():
            lines.append(f"| {label} | {r['done']} | {r['wall_s']:.1f} | {r['grasps_per_s']:.1f} |")
        cg = batch.get("cyberglove_all")
        if cg:
            lines.append(
                f"| every CyberGlove repetition, four fingers, 2 local workers | {cg['done']} of "
                f"{cg['repetitions']} | {cg['wall_s']:.1f} | {cg['done'] / cg['wall_s']:.1f} |"
            )
        sc = t["scaling_1_to_2"]["measured"]
        lines += ["", f"Scaling efficiency 1 -> 2 workers: {sc:.2f}.", ""]
    return lines


def _ocp_3d(load: Loader) -> list[str]:
    """The ``ocp_3d`` table: the 3D hand's solve against IPOPT and its sliding window."""
    doc = load("ocp_3d")
    if not doc or "figures" not in doc:
        return []
    f = doc["figures"]
    return [
        f"**The whole hand in 3D** (`ocp_3d`: {doc['problem']}, five fingers, 1 s at "
        f"{doc['fps']:g} fps; {doc['solver_path']}); targets: {_targets(doc)}.",
        "",
        "| warm [ms] | cold [ms] | cold, new shape [ms] | vs IPOPT (warm) | window of 7: "
        "median / p99 [ms] | key-frame error [mm] | bound violation [deg] |",
        "|---|---|---|---|---|---|---|",
        f"| {f['warm_median_ms']:.2f} | {f['cold_median_ms']:.2f} | "
        f"{f['cold_new_shape_median_ms']:.2f} | {f['speedup_warm_vs_ipopt']:.0f}x | "
        f"{f['window_7_median_ms']:.2f} / {f['window_7_p99_ms']:.2f} | "
        f"{f['max_keyframe_error_mm']:.1e} | {f['max_bound_violation_deg_dense']:.1e} |",
        "",
        *_ocp_3d_more(doc),
    ]


def _ocp_3d_more(doc: dict[str, Any]) -> list[str]:
    """The ``ocp_3d`` block's second configurations: two threads, the window's options."""
    two, own = doc.get("two_threads"), doc.get("window_with_problem_options")
    if not two or not own:
        return []
    st = own["per_keyframe_s"]
    return [
        f"The fast solver with the fingers on two threads: warm {two['warm_median_ms']:.2f} ms, "
        f"{two['speedup_warm_vs_ipopt']:.0f}x IPOPT (targets: {_targets(two)}). The window "
        "above runs "
        f"{doc['window']['options']}; with the problem's own options (exact_touches "
        f"{'on' if own['exact_touches'] else 'off'}, {own['threads']} thread): median "
        f"{1e3 * st['median']:.2f} ms, p99 {1e3 * st['p99']:.2f} ms.",
        "",
    ]


def _ocp_object(load: Loader) -> list[str]:
    """The ``ocp_object`` table: the OCP grasping an object."""
    doc = load("ocp_object")
    if not doc or "cases" not in doc:
        return []
    lines = [
        f"**Grasping an object** (`ocp_object`); targets: {_targets(doc)}.",
        "",
        "| problem | with objects [s] | without [s] | ratio | key frames moved (deepest) "
        "| penetration, dense [mm] | the object-free answer's [mm] | contact [mm] "
        "| answer moved [deg] | fingers solved again (by whom) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["cases"].values():
        contact = c["contact_error_mm"]
        again = c.get("object_solves", {})
        who = ", ".join(f"{f} {v.get('solver', 'ipopt')}" for f, v in again.items()) or "-"
        lines.append(
            f"| {c['problem']} | {c['wall_with_objects_s']:.2f} | "
            f"{c['wall_without_objects_s']:.4f} | {c['ratio']:.0f} | {c['keyframes_inside']} "
            f"({c['keyframes_deepest_mm']:.2f} mm) | {c['penetration_dense_mm']:.1e} | "
            f"{c['penetration_dense_without_rows_mm']:.2f} | "
            f"{'-' if contact is None else f'{contact:.1e}'} | "
            f"{c['change_from_object_free_deg']:.1f} | {who} |"
        )
    lines += [
        "",
        f"Warm: {doc.get('warm_definition', 'warm re-solves')}; the sliding window: "
        "the clip with glove noise pushed key frame by key frame (three runs).",
        "",
        "| problem | warm with objects [s] | warm without [s] | ratio | warm - cold, same key "
        "frames [deg] | window of 7: median / p99 [s] | window - cold [deg] | window's deepest "
        "[mm] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["cases"].values():
        w, win = c.get("warm"), c.get("window")
        if not w or not win or not isinstance(win, dict):
            continue
        lines.append(
            f"| {c['problem']} | {w['with_objects_median_s']:.3f} | "
            f"{w['without_objects_median_s']:.4f} | {w['ratio']:.0f} | "
            f"{w['warm_minus_cold_same_keyframes_deg']:.1e} | {win['push_s']['median']:.3f} / "
            f"{win['push_s']['p99']:.3f} | {win['window_minus_cold_deg']:.1e} | "
            f"{win['deepest_mm']:.1e} |"
        )
    return [*lines, ""]


def _export(load: Loader) -> list[str]:
    """The ``export`` table: the 3D CyberGlove trajectory in every motion format."""
    doc = load("export")
    if not doc or "formats" not in doc:
        return []
    lines = [
        f"**Motion out** (`export`: {doc['problem']}, {doc['duration_s']:.1f} s at 120 fps, "
        f"{doc['frames_per_finger']} frames a finger, the 3D hand); targets: {_targets(doc)}.",
        "",
        "| format | write from the solve [s] | `export` from the JSON [s] | size [kB] |",
        "|---|---|---|---|",
    ]
    for name, row in doc["formats"].items():
        if "seconds" in row:
            exported = row.get("export_from_json_s")
            cell = "-" if exported is None else f"{exported:.3f}"
            lines.append(f"| {name} | {row['seconds']:.3f} | {cell} | {row['bytes'] / 1000:.0f} |")
        else:
            lines.append(f"| {name} | refused: {row['refused']} | - | - |")
    return [*lines, ""]


def _real_data_3d(load: Loader) -> list[str]:
    """The ``real_data_3d`` table: every joint channel, the OCP against joint-pchip."""
    doc = load("real_data_3d")
    if not doc or "joint_rms_median_deg" not in doc:
        return []
    med = doc["joint_rms_median_deg"]
    ratio = doc["ocp_over_pchip_by_joint"]
    tips = doc["tip_rms_3d_median_mm"]
    lines = [
        f"**Real recordings on the 3D hand** (`real_data_3d`: {doc['problem']}, "
        f"{doc['repetitions']} repetitions, every joint channel, median over repetitions of "
        f"the RMS at the samples between 80 ms key frames); targets: {_targets(doc)}. "
        f"3D fingertip RMS: ocp {tips.get('ocp', float('nan')):.3f} mm, joint-pchip "
        f"{tips.get('joint-pchip', float('nan')):.3f} mm.",
        "",
        "| joint | ocp [deg] | joint-pchip [deg] | ocp / pchip |",
        "|---|---|---|---|",
    ]
    for j, r in ratio.items():
        lines.append(f"| {j} | {med['ocp'][j]:.3f} | {med['joint-pchip'][j]:.3f} | {r:.3f} |")
    return [*lines, ""]


def _repair(load: Loader) -> list[str]:
    """The ``repair`` table: a lost finger filled in, leave-one-subject-out."""
    doc = load("repair")
    if not doc or "change_model" not in doc:
        return []
    lines = [
        f"**A finger the glove loses** (`repair`, median gap RMS [deg]); targets: {_targets(doc)}.",
        "",
        "| finger @ gap | gaps | hold | live | below hold | PCHIP | synergy | offline "
        "| below PCHIP | posture model: live, synergy |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in doc["change_model"].items():
        m = r["median_rms_deg"]
        pm = doc["posture_model"][key]["median_rms_deg"]
        lines.append(
            f"| {key} | {r['gaps']} | {m['hold']:.2f} | {m['live']:.2f} | "
            f"{r['live_below_hold']:.0%} | {m['pchip']:.2f} | {m['synergy']:.2f} | "
            f"{m['offline']:.2f} | {r['offline_below_pchip']:.0%} | "
            f"{pm['live']:.2f}, {pm['synergy']:.2f} |"
        )
    return [*lines, ""]


SECTIONS: tuple[Callable[[Loader], list[str]], ...] = (
    _ik_paper,
    _ocp_paper_full_hand,
    _ocp_long,
    _ocp_window,
    _ocp_3d,
    _ocp_object,
    _repair,
    _export,
    _ocp_touches_off,
    _real_data,
    _real_data_3d,
    _cli_startup,
    _cli_solve,
    _real_sweep,
    _glove,
    _live,
    _batch,
)
"""Each block's tables, in the order the summary shows them."""


def summary_markdown(out_dir: Path) -> str:
    """Markdown tables of the benchmark JSON files in ``out_dir`` (one section a block)."""

    def load(name: str) -> dict[str, Any] | None:
        p = out_dir / f"{name}.json"
        return json.loads(p.read_text()) if p.exists() else None

    return "\n".join(line for section in SECTIONS for line in section(load))
