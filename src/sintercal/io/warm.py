"""Compile (or load from numba's on-disk cache) every kernel a run will use, in one process.

Many jobs compiling at once race on numba's cache (notably on shared filesystems); the pipeline
runs :func:`warm_kernels` in one local job before any parallel one.
"""

from __future__ import annotations

import numpy as np


def warm_kernels(case_paths=()) -> list[str]:
    """Run one tiny simulation per distinct (contact law, heat, fidelity) of the cases and one trace.

    Parameters
    ----------
    case_paths : sequence of path
        Case files of the run.

    Returns
    -------
    list of str
        What was warmed (for the job's marker file).
    """
    from sintercal.config import load_case
    from sintercal.engine import build_scene, simulate
    from sintercal.optics.tracer import DoubletOptics, trace_doublet

    done, seen = [], set()
    flat = (0.0, 1.0, np.full(2, 0.5), np.full(2, 0.5))
    for path in case_paths:
        case = load_case(path)
        key = (case["contact"]["law"], case["scene"].get("heat"), case["integration"].get("fidelity"))
        if key in seen:
            continue
        seen.add(key)
        scene = build_scene(case, absorption=flat if case["scene"].get("laser") else None)
        simulate(scene, n=1)
        done.append(f"engine {key} via {case['name']}")
        if case["scene"].get("laser"):
            trace_doublet(0.1, DoubletOptics.from_material(case["material"]), n_rays=16, seed=0)
            done.append(f"optics exact via {case['name']}")
    return done
