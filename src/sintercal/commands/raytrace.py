"""``sintercal raytrace``: e_abs per particle at given overlap ratios, one CSV row per overlap."""

from __future__ import annotations

import argparse
import logging
import re

from ..errors import InputError
from . import check_output, plain

log = logging.getLogger(__name__)
COLUMNS = ("overlap_ratio", "e_abs_particle1", "e_abs_particle2", "e_abs_total", "escaped", "std_error", "seconds")


def parse_overlaps(text: str) -> list[float]:
    """``"R1,R2,..."`` -> floats (validated later against [−1, 1])."""
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise InputError(f"--overlap = {text!r} is invalid: expected comma-separated numbers r = δ/(2R)") from None
    if not vals:
        raise InputError(f"--overlap = {text!r} is invalid: expected at least one overlap ratio")
    return vals


def add_optics_arguments(p: argparse.ArgumentParser, rays_default: int | None, sampling_default: str) -> None:
    """Options shared with ``absorption-fit``."""
    p.add_argument("--material", required=True, help="material name, read from ./config/materials/<name>.yaml (pa12, ps), or a YAML path")
    p.add_argument("--rays", type=int, default=rays_default, required=rays_default is None,
                   help="seed rays per evaluation (bounded by sintercal.optics.tracer.MAX_RAYS: all rays "
                        "are held in memory at once)")
    p.add_argument("--seed", type=int, default=0, help="root seed (same seed => identical results)")
    p.add_argument("--method", choices=("exact", "marching"), default="exact",
                   help="exact union intersection (default) or the reference's step marching")
    p.add_argument("--angle", type=float, default=None,
                   help="beam angle from the downward bed normal, degrees (default: material, 30)")
    p.add_argument("--sampling", choices=("random", "sobol"), default=sampling_default,
                   help=f"beam-disc sampling: uniform random (as the reference) or scrambled Sobol "
                        f"(default {sampling_default})")


def run(args) -> int:
    from ..config.loader import load_material
    from ..optics.io import write_csv
    from ..optics.tracer import DoubletOptics, trace_doublet

    check_output("--out", args.out, (".csv",))
    if not 0.0 < args.step_fraction <= 1.0:
        raise InputError(f"--step-fraction must lie in (0, 1], got {args.step_fraction}")
    if args.method == "exact" and args.step_fraction != 0.1:
        log.warning("--step-fraction %g is ignored by the exact method (only --method marching steps)",
                    args.step_fraction)
    overlaps = parse_overlaps(args.overlap)
    optics = DoubletOptics.from_material(load_material(args.material), angle_deg=args.angle)
    rows = [trace_doublet(r, optics, args.rays, args.seed, args.method, args.sampling,
                          args.step_fraction).row() for r in overlaps]
    write_csv(args.out, {c: [row[c] for row in rows] for c in COLUMNS})
    log.info("wrote %d rows to %s", len(rows), args.out)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("raytrace", help="trace the laser through a particle doublet",
                              description=plain(__doc__))
    add_optics_arguments(p, rays_default=None, sampling_default="random")
    p.add_argument("--overlap", required=True, help="comma-separated overlap ratios r = δ/(2R) in [-1, 1]")
    p.add_argument("--step-fraction", type=float, default=0.1, help="marching step / enlarged diameter")
    p.add_argument("--out", required=True, help="output CSV (its directory must exist)")
    # let "--overlap -0.2,0,0.5" through: argparse takes a leading "-" for an option unless the word
    # looks like a negative number, and its default pattern knows no comma lists
    p._negative_number_matcher = re.compile(r"^-\d*\.?\d+(e[-+]?\d+)?(,[-+.\deE]*)*$")
    p.set_defaults(func=run)
