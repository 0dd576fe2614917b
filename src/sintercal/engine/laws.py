"""The contact laws: one record per law, read by :func:`.simulate`, the warm-up, the CLI and the tests.

A :class:`ContactLaw` names everything the engine needs of a law: how many parameter columns of
its own it adds to the one layout (:mod:`.layout`), its validity check and packer, the run entry
point under each fidelity, the kernel groups the warm-up compiles for it, and which fidelities it
runs. Adding a law is its module (kernel, ``check``, ``pack``, ``run``, ``warm``) plus one entry in
:data:`CONTACT_LAWS` here and its name in the case schema's ``contact.law`` enum (a test checks the
enum against this registry); docs/engine.md, "Adding a contact law".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from typing import Callable

from ..errors import SintercalError
from . import kinetic, pair

#: fidelities a case may ask for (``integration.fidelity``; docs/engine.md, "Fidelity")
FIDELITIES = ("auto", "dynamic", "quasistatic")

#: the spring laws' fidelities: each as asked, their kernel groups (auto runs both kernels)
_SPRING_FIDELITY = {"auto": "auto", "dynamic": "dynamic", "quasistatic": "quasistatic"}
_SPRING_GROUPS = {"auto": ("quasistatic", "dynamic"), "dynamic": ("dynamic",), "quasistatic": ("quasistatic",)}


@dataclass(frozen=True)
class ContactLaw:
    """One contact law of the engine.

    Attributes
    ----------
    name : str
        The case's ``contact.law``.
    summary : str
        One line for help texts.
    check : callable
        ``check(values, scene)``: raise :class:`~sintercal.errors.InputError` for values (model
        parameter -> float array[N], SI, all finite) the law cannot run.
    pack : callable
        ``pack(P, values, scene)``: fill the law's part of the parameter matrix ``P`` (its own block
        of ``columns`` columns after ``layout.N_PARAMS``; the shared columns are filled already).
    run : callable
        ``run(scene, P, fidelity)`` -> :class:`~sintercal.engine.result.SimulationResult`, with
        ``fidelity`` one of the values of ``fidelity``.
    warm : callable
        ``warm(scene, P, group)``: compile (or load) the kernels of one of its ``groups``.
    fidelity : dict
        Requested fidelity -> the fidelity the law runs (a law without inertia runs
        ``quasistatic`` whatever is asked).
    groups : dict
        Run fidelity -> the warm-up kernel groups it needs, in warm-up order.
    columns : int
        Parameter columns of its own after the shared ones.
    note : str
        Why a requested fidelity is replaced, logged when it is.
    heated_dynamic_warning : str
        Logged when the law runs dynamic with the laser on (empty: nothing to say).
    """

    name: str
    summary: str
    check: Callable
    pack: Callable
    run: Callable
    warm: Callable
    fidelity: dict = field(default_factory=lambda: dict(_SPRING_FIDELITY))
    groups: dict = field(default_factory=lambda: dict(_SPRING_GROUPS))
    columns: int = 0
    note: str = ""
    heated_dynamic_warning: str = ""

    def kernel_groups(self) -> tuple[str, ...]:
        """Every warm-up group this law may need, in warm-up order (that of ``groups``)."""
        return tuple(dict.fromkeys(g for groups in self.groups.values() for g in groups))


def _spring(name: str, summary: str, **extra) -> ContactLaw:
    return ContactLaw(name=name, summary=summary, check=pair.check, pack=pair.pack,
                      run=partial(pair.run, law=name), warm=partial(pair.warm, law=name), **extra)


CONTACT_LAWS: dict[str, ContactLaw] = {law.name: law for law in (
    _spring("mercurydpm", "MercuryDPM's SinterLin, explicit delta_p update (operation-for-operation parity)",
            fidelity={**_SPRING_FIDELITY, "auto": "dynamic"},
            note="the mercurydpm law is the operation-for-operation parity mode",
            heated_dynamic_warning="the explicit mercurydpm delta_p update is stiff at large C1 and is not "
                                   "converged at dt = t_c/50 (docs/model.md section 6); use mercurydpm_stable "
                                   "or paper for calibration"),
    _spring("mercurydpm_stable", "the same law with a stable (implicit) delta_p update"),
    _spring("paper", "the paper's Eq. 7-24 made consistent (docs/model.md section 3)"),
    ContactLaw(name="kinetic", summary="quasi-static viscous sintering with eta(T), no spring, no inertia",
               check=kinetic.check, pack=kinetic.pack, run=kinetic.run, warm=kinetic.warm,
               fidelity=dict.fromkeys(FIDELITIES, "quasistatic"), groups={"quasistatic": ("kinetic",)},
               columns=kinetic.N_COLUMNS, note="the kinetic law has no inertia"),
)}


def contact_law(name: str) -> ContactLaw:
    """The registry's record of law ``name``.

    Raises
    ------
    SintercalError
        For a name the engine does not know.
    """
    try:
        return CONTACT_LAWS[name]
    except KeyError:
        raise SintercalError(f"unknown contact law {name!r}; known: {sorted(CONTACT_LAWS)}") from None


def run_fidelity(name: str, fidelity: str) -> str:
    """The fidelity law ``name`` runs when ``fidelity`` is asked for."""
    if fidelity not in FIDELITIES:
        raise SintercalError(f"unknown fidelity {fidelity!r}; known: {list(FIDELITIES)}")
    return contact_law(name).fidelity[fidelity]


def kernel_groups(name: str, fidelity: str) -> tuple[str, ...]:
    """The warm-up kernel groups a run of law ``name`` under ``fidelity`` (as asked) needs."""
    return contact_law(name).groups[run_fidelity(name, fidelity)]
