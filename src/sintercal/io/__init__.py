"""sintercal.io: file formats between the library and the pipeline.

The problem definition (case -> space, observations, batch model) is :mod:`sintercal.problem`;
a case's tables are computed by :mod:`sintercal.outputs` and written here; kernel warm-up is
:mod:`sintercal.engine.warm`; config checks are :mod:`sintercal.config.check`; whole-file writes
are :func:`sintercal.atomic.write_atomically`.

* :mod:`.seeds` -- job seeds from the config seed and (case, iteration, batch);
* :mod:`.batch` -- one DEM batch per HDF5 file, and gathering them;
* :mod:`.absorption` -- ray-trace grid and absorption table files;
* :mod:`.tables` -- the CSV outputs (12 significant digits, snake_case with unit suffixes);
* :mod:`.results` -- pooled posterior, posterior predictive and ``results/{case}/calibration.h5``.

Submodules are imported explicitly (``from sintercal.io.tables import write_csv``).
"""
