"""The ``ocp-hand synergies`` commands (their parser: :mod:`ocp_hand.cli.synergies`)."""

from __future__ import annotations

import argparse
import shlex
import sys

import numpy as np

from ..sources.cyberglove import load_repetitions
from ..synergy.fit import fit_model
from ..synergy.model import default_model_path, load_model


def cmd_fit(args: argparse.Namespace) -> int:
    """Fit a model (and its offline rule) and write it."""
    reps = load_repetitions(args.data)
    command = "ocp-hand synergies fit " + shlex.join(sys.argv[3:])
    model = fit_model(reps, args.exclude_subject, args.kind, command=command)
    model.save(args.output)
    p = model.provenance
    print(
        f"fitted a {p['kind']} model on {p['repetitions']} repetitions of subjects "
        f"{', '.join(map(str, p['subjects']))} ({p['rows']} rows) -> {args.output}"
    )
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """Print a model's channels, principal components, rule and provenance."""
    path = args.model or default_model_path()
    model = load_model(path)
    share, comps = model.components()
    p = model.provenance
    print(f"{path}: {p.get('kind', '?')} model, {len(model.channels)} channels")
    for k, v in p.items():
        print(f"  {k}: {v}")
    print("variance per principal component (cumulative):")
    cum = np.cumsum(share)
    for i in range(min(8, share.size)):
        top = np.argsort(-np.abs(comps[i]))[:3]
        lead = ", ".join(f"{model.channels[j]} {comps[i][j]:+.2f}" for j in top)
        print(f"  PC{i + 1}: {share[i]:6.1%} ({cum[i]:6.1%})  {lead}")
    print("channels (sd [deg]):")
    sd = np.sqrt(np.diag(model.cov_deg2))
    print("  " + ", ".join(f"{c} {s:.1f}" for c, s in zip(model.channels, sd, strict=True)))
    ms = model.period_s * 1000
    print(f"offline rule: synergy weight by gap length (key frames of {ms:g} ms)")
    for f, w in model.offline_weight.items():
        print(f"  {f}: " + " ".join(f"{x:.1f}" for x in w))
    return 0
