"""The filter's pooled mixture density over a long run: this checkout against another commit.

Every analysis of the filter evaluates ``log q_mix`` at all pooled samples, the mixture of every
proposal so far (:func:`sintercal.calibration.posterior.log_mixture_density`, memoised across
iterations as the filter's loop does). Over a long run (a pooled PS case: about 150 iterations of
400 samples) that is a large share of the filter's own time. This script replays such a run in
that case's parameter space (``--case``, its population prior and centred effects included) on
synthetic proposals (five-component Gaussian mixtures in the normalised coordinates, the uniform
design first) and times each iteration's call, in a fresh process per commit,
alternating the commits ``--repeat`` times so that both see the same machine. Each commit's values
are hashed too: equal hashes mean the two give the same densities bit for bit.

Writes ``benchmarks/out/mixture_density.csv`` (``ref, commit, repeat, iteration, seconds,
values_sha256``) and ``mixture_density.png``; prints each commit's total and the ratio.

    python benchmarks/mixture_density.py --baseline cb06c23
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out"


def worker(case_path: str, iterations: int, n_samples: int, seed: int) -> dict:
    """Replay the memoised density over ``iterations`` iterations; seconds per call and a hash."""
    from sintercal.calibration.posterior import ProposalDensities, log_mixture_density
    from sintercal.calibration.proposal import Mixture
    from sintercal.config import load_case
    from sintercal.problem import space_from_case

    rng = np.random.default_rng(seed)
    space = space_from_case(load_case(case_path))
    dim = space.sampled_dim

    def draws():
        return space.from_unit(rng.uniform(size=(n_samples, space.dim)))

    proposals, samples = [None], [draws()]
    for _ in range(iterations - 1):
        a = rng.normal(size=(5, dim, dim)) / np.sqrt(dim)
        proposals.append(Mixture(rng.dirichlet(np.ones(5)), rng.normal(size=(5, dim)),
                                 a @ a.transpose(0, 2, 1) + 0.05 * np.eye(dim)))
        samples.append(draws())
    memo, seconds, digest = ProposalDensities(), [], hashlib.sha256()
    for k in range(1, iterations + 1):
        t0 = time.perf_counter()
        values = log_mixture_density(space, samples[:k], proposals[:k], memo)
        seconds.append(time.perf_counter() - t0)
        digest.update(values.tobytes())
    return {"seconds": seconds, "sha256": digest.hexdigest()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="the commit to compare with")
    ap.add_argument("--refs", nargs="+", default=["HEAD"], help="commits besides the baseline")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--samples", type=int, default=400, help="samples per iteration")
    ap.add_argument("--case", default="config/cases/ps_joint_kinetic_pooled.yaml",
                    help="the case whose parameter space the run is replayed in (relative to the repository)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.case, args.iterations, args.samples, int(args.worker))))
        return 0

    import pandas as pd

    sys.path.insert(0, str(REPO / "benchmarks"))
    from pipeline import clone

    refs = [args.baseline, *args.refs]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        roots = {}
        for ref in refs:
            roots[ref] = (Path(tmp) / ref.replace("/", "_"), None)
            roots[ref] = (roots[ref][0], clone(ref, roots[ref][0]))
        for rep in range(args.repeat):
            for ref in refs:
                root, commit = roots[ref]
                env = dict(os.environ, PYTHONPATH=str(root / "src"), OMP_NUM_THREADS="1",
                           OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
                res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--baseline", ref,
                                      "--iterations", str(args.iterations), "--samples", str(args.samples),
                                      "--case", str(root / args.case), "--worker", "0"],
                                     env=env, capture_output=True, text=True, check=True)
                got = json.loads(res.stdout.strip().splitlines()[-1])
                rows += [{"ref": ref, "commit": commit, "repeat": rep, "iteration": k,
                          "seconds": s, "values_sha256": got["sha256"]} for k, s in enumerate(got["seconds"])]
    table = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "mixture_density.csv", index=False)
    total = table.groupby(["ref", "commit", "repeat"], sort=False)["seconds"].sum().unstack("repeat")
    print(f"log_mixture_density over {args.iterations} iterations of {args.samples} samples in the "
          f"space of {args.case} (seconds per run; load {os.getloadavg()[0]:.1f}):")
    print(total.round(2).to_string())
    base = total.loc[args.baseline].min(axis=1).iloc[0]
    for ref in args.refs:
        print(f"{ref} / {args.baseline} (best of {args.repeat}): {total.loc[ref].min(axis=1).iloc[0] / base:.2f}")
    hashes = table.groupby("ref")["values_sha256"].unique()
    print("values bit for bit the same:", all(len(h) == 1 for h in hashes) and len(set(h[0] for h in hashes)) == 1)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for (ref, commit), g in table.groupby(["ref", "commit"], sort=False):
        best = g.groupby("iteration")["seconds"].min()
        ax.plot(best.index, best.to_numpy() * 1e3, label=f"{ref} ({commit})")
    ax.set(xlabel="iteration", ylabel="log_mixture_density [ms]",
           title=f"pooled mixture density, {args.samples} samples per iteration")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "mixture_density.png", dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
