"""sintercal.io: non-numerical glue between the library and the pipeline.

* :mod:`.job` -- job set-up (single-threaded BLAS, logging); imports nothing numerical, so a
  script can call it before numpy is loaded;
* :mod:`.seeds` -- job seeds from the config seed and (case, iteration, batch);
* :mod:`.model` -- a case as a calibration problem (parameter space, observations) and the batch
  model ``theta[N, p] -> curves`` around the engine;
* :mod:`.batch` -- one DEM batch per HDF5 file, and gathering them;
* :mod:`.absorption` -- ray-trace grid and absorption table files;
* :mod:`.tables` -- the CSV outputs (float64 round-trip, snake_case with unit suffixes);
* :mod:`.results` -- pooled posterior, posterior predictive and ``results/{case}/calibration.h5``;
* :mod:`.warm` -- compile numba kernels once.

Submodules are imported explicitly (``from sintercal.io.tables import write_csv``).
"""
