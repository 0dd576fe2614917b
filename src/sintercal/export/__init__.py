"""Export of a calibrated posterior to other DEM codes (pure Python; nothing here runs them).

:mod:`.mercurydpm` turns a case's parameter sets into MercuryDPM species values, chooses and checks
the time step of MercuryDPM's explicit update with our own engine, and writes a driver directory.
"""

from .mercurydpm import (
    ExportRefused,
    TimeStepCheck,
    check_time_step,
    driver_runs,
    exportable_law,
    read_parameter_file,
    write_export,
)

__all__ = ["ExportRefused", "TimeStepCheck", "check_time_step", "driver_runs", "exportable_law",
           "read_parameter_file", "write_export"]
