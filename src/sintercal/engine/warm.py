"""Compile (or load from numba's on-disk cache) every kernel a run will use, before parallel jobs.

Many jobs compiling at once race on numba's cache (notably on shared filesystems) and repeat the
work; the pipeline runs :func:`warm_kernels` first, one local job per kernel group of
:func:`warm_groups` (``dynamic`` and ``quasistatic`` engine kernels, ``optics`` tracer kernels).
The groups compile disjoint top-level kernels, so their jobs may run at the same time: the cold
compile of a run is the longest group, not the sum.
"""

from __future__ import annotations

from sintercal.config import Case
from sintercal.engine.laws import CONTACT_LAWS, contact_law, kernel_groups

#: Kernel groups, in the order a run needs them least urgently last: the laws' (:mod:`.laws`), then the tracer's.
GROUPS = tuple(dict.fromkeys(g for law in CONTACT_LAWS.values() for g in law.kernel_groups())) + ("optics",)


def engine_groups(case: Case) -> tuple[str, ...]:
    """The engine kernels :func:`sintercal.engine.simulate` runs for a case's law and fidelity."""
    return kernel_groups(case.contact.law, case.integration.fidelity)


def group_laws(group: str) -> list[str]:
    """The contact laws whose kernels a group holds.

    The law is an argument of the compiled kernels, not a compile-time choice, so one warm-up
    of a group serves every law in it, whichever of them a run's cases use: what a warm-up job
    depends on is this list (it changes when the engine gains a law), not the case files.
    """
    if group not in GROUPS:
        raise ValueError(f"unknown kernel group {group!r}; known: {list(GROUPS)}")
    return sorted(law.name for law in CONTACT_LAWS.values() if group in law.kernel_groups())


def warm_groups(cases) -> list[str]:
    """The kernel groups the loaded ``cases`` need (subset of :data:`GROUPS`, in that order).

    Every case needs the tracer (the pipeline traces each case's material); laser or not.
    """
    need = {"optics"} if cases else set()
    for case in cases:
        need.update(engine_groups(case))
    return [g for g in GROUPS if g in need]


def warm_kernels(case_paths=(), groups=None) -> list[str]:
    """Run one tiny simulation per distinct (contact law, heat, fidelity) of the cases and one trace.

    Parameters
    ----------
    case_paths : sequence of path
        Case files of the run.
    groups : sequence of str, optional
        Kernel groups to compile (:data:`GROUPS`); default: all that the cases need.

    Returns
    -------
    list of str
        What was warmed (for the job's marker file).
    """
    import numpy as np

    from sintercal.config import load_case

    cases = [load_case(p) for p in case_paths]
    groups = list(warm_groups(cases) if groups is None else groups)
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        raise ValueError(f"unknown kernel groups {unknown}; known: {list(GROUPS)}")
    done, seen = [], set()
    engine = [g for g in groups if g != "optics"]
    if engine:
        from sintercal.config import uses_traced_absorption
        from sintercal.engine import build_scene

        # compiling needs a table of the engine's types only, not the material's traced values: a
        # flat one keeps the warm-up independent of the trace (which the pipeline runs beside it)
        flat = (0.0, 1.0, np.full(2, 0.5), np.full(2, 0.5))
        for case in cases:
            for group in engine_groups(case):
                key = (case.contact.law, case.scene.heat, group)
                if group not in engine or key in seen:
                    continue
                seen.add(key)
                scene = build_scene(case, absorption=flat if uses_traced_absorption(case) else None)
                contact_law(scene.law).warm(scene, scene.matrix(None, 1), group)
                done.append(f"engine {key} via {case.name}")
    if "optics" in groups and cases:
        from sintercal.optics.tracer import DoubletOptics, trace_doublet

        trace_doublet(0.1, DoubletOptics.from_material(cases[0].material), n_rays=16, seed=0)
        done.append(f"optics exact via {cases[0].name}")
    return done
