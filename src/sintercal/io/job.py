"""Set-up shared by the pipeline's scripts: single-threaded BLAS, logging to the job's log file.

Scripts set the thread variables themselves *before* importing numpy (this module imports nothing
numerical at import time, but the caller may already have); :func:`start_job` repeats it for child
processes and routes Python logging and warnings to ``snakemake.log[0]``.
"""

from __future__ import annotations

import logging
import os
import sys

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def single_threaded_blas() -> None:
    """Pin BLAS/OpenMP to one thread (the 2-core machine is shared; oversubscription is ~10x slower)."""
    for var in THREAD_VARIABLES:
        os.environ[var] = "1"


def start_job(smk, name: str = "sintercal") -> logging.Logger:
    """Configure a job from its ``snakemake`` object.

    * logging (INFO), warnings and an uncaught exception's traceback go to ``smk.log[0]`` (if the
      rule has a log) and to stderr;
    * numba uses ``smk.threads`` threads.

    Returns
    -------
    logging.Logger
    """
    single_threaded_blas()
    handlers = [logging.StreamHandler(sys.stderr)]
    if len(smk.log):
        os.makedirs(os.path.dirname(os.path.abspath(smk.log[0])), exist_ok=True)
        handlers.append(logging.FileHandler(smk.log[0], mode="w"))
    logging.basicConfig(level=logging.INFO, handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.captureWarnings(True)
    try:
        import numba

        numba.set_num_threads(max(1, min(int(smk.threads), numba.config.NUMBA_NUM_THREADS)))
    except (ImportError, ValueError):
        pass
    log = logging.getLogger(name)

    def _log_uncaught(kind, value, tb):  # the traceback also lands in the job's log file
        log.critical("job failed: %s: %s", kind.__name__, value, exc_info=(kind, value, tb))

    sys.excepthook = _log_uncaught
    log.info("rule %s, wildcards %s, threads %s", smk.rule, dict(smk.wildcards), smk.threads)
    return log
