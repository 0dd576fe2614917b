"""Exceptions shared by all layers; every message names the file, key and value at fault."""


class SintercalError(Exception):
    """Base class for errors that users can fix (bad input, bad configuration)."""


class ConfigError(SintercalError, ValueError):
    """A configuration file or value is invalid.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    file : str, optional
        The file the value came from.
    key : str, optional
        Dotted path of the key within the file (e.g. ``scene.radius_m``).
    value : object, optional
        The offending value.
    """

    def __init__(self, message, file=None, key=None, value=None):
        self.file, self.key, self.value, self.message = file, key, value, message
        where = []
        if file is not None:
            where.append(f"{file}")
        if key is not None:
            where.append(f"key '{key}'")
        if value is not None:
            # a numpy scalar as the number it is (its repr reads np.float64(nan))
            scalar = type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 0
            shown = value.item() if scalar else value
            where.append(f"value {shown!r}")
        prefix = ": ".join([", ".join(where)]) + ": " if where else ""
        super().__init__(prefix + message)


class InputError(SintercalError, ValueError):
    """An argument passed to a library function is out of its physical or logical range."""


class StoreError(SintercalError):
    """A stored result (a calibration store's HDF5 file) is damaged or was changed after it was
    written; the message names the file and how to recompute it."""
