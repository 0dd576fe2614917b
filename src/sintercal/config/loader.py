"""Load YAML configuration files and validate them against the package's JSON schemas.

Every error is a :class:`sintercal.errors.ConfigError` naming the file, the key (dotted path), the
value and what was expected. YAML is read with ``yaml.safe_load`` only.
"""

from __future__ import annotations

import copy
import re
import json
import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jsonschema
import yaml

from ..errors import ConfigError

#: Largest YAML file the loader reads [bytes]; case, material and configuration files are a few kB
#: (measured series live in CSV files), so anything near this is a mistake, not a configuration.
MAX_YAML_BYTES = 1 << 20
#: Most aliases (``*name``) in one YAML file: a few are handy, hundreds are an expansion bomb.
MAX_YAML_ALIASES = 50
#: Most nodes of one YAML document with every alias expanded (each alias counts its whole node):
#: bounds what the schema validation and the copies of a case have to walk.
MAX_YAML_NODES = 100_000


class _Refused(yaml.YAMLError):
    """A YAML document the loader will not construct (what and where, plus the key if known)."""

    def __init__(self, message, key=None):
        super().__init__(message)
        self.message, self.key = message, key


def _line(node_or_event) -> int:
    return node_or_event.start_mark.line + 1


def _expanded_nodes(root) -> int:
    """Nodes of the document under ``root`` with every alias expanded (shared nodes counted once per
    reference), computed once per distinct node; a node that contains itself is refused."""
    sizes = {}

    def size(node):
        key = id(node)
        if key in sizes:
            if sizes[key] is None:
                raise _Refused(f"line {_line(node)}: an alias refers to a node that contains it")
            return sizes[key]
        sizes[key] = None
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = []
        sizes[key] = 1 + sum(size(c) for c in children)
        return sizes[key]

    return size(root)


class _SafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-6`` and ``1.65e9`` as floats (YAML 1.2 style), and
    refuses duplicate keys and alias bombs.

    PyYAML follows YAML 1.1, where an exponent needs a sign and a mantissa a dot, so ``1e-6`` would
    silently become the *string* "1e-6" -- a trap in a file full of SI values. A repeated key
    would silently replace the first one (a second ``end_time_s`` wins). Aliases are limited to
    :data:`MAX_YAML_ALIASES` and the expanded document to :data:`MAX_YAML_NODES` nodes before
    anything is constructed, so a few kB of nested aliases cannot take minutes and gigabytes.
    """

    def __init__(self, stream):
        super().__init__(stream)
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _Refused(f"line {_line(self.peek_event())}: more than {MAX_YAML_ALIASES} YAML "
                               "aliases (*name); write the values out instead")
        return super().compose_node(parent, index)

    def construct_document(self, node):
        n = _expanded_nodes(node)
        if n > MAX_YAML_NODES:
            raise _Refused(f"its aliases expand to {n} nodes, more than {MAX_YAML_NODES}; write the "
                           "values out instead")
        return super().construct_document(node)

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # "<<: *base" keys may be overridden: that is what a merge is for
                key = self.construct_object(key_node, deep=True)
                try:
                    if key in first:
                        raise _Refused(f"duplicate key on line {_line(key_node)} (first on line "
                                       f"{first[key]}); the second would silently replace the first: "
                                       "keep one", key=str(key))
                    first[key] = _line(key_node)
                except TypeError:
                    continue  # an unhashable key: the base class reports it
        return super().construct_mapping(node, deep=deep)


_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)$|^[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."),
)


@lru_cache(maxsize=None)
def _schema(name: str) -> dict:
    text = resources.files("sintercal").joinpath("schemas", f"{name}.schema.json").read_text()
    return json.loads(text)


def load_yaml(path: str | os.PathLike) -> dict:
    """Read a YAML mapping with a ``SafeLoader`` (no arbitrary objects).

    Raises
    ------
    ConfigError
        If the file is missing, larger than :data:`MAX_YAML_BYTES`, is not valid YAML, repeats a
        key, has more aliases than :data:`MAX_YAML_ALIASES` or expands beyond
        :data:`MAX_YAML_NODES` nodes, or does not hold a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=str(path))
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ConfigError(f"file is {size} bytes, more than the {MAX_YAML_BYTES} bytes (1 MiB) a case, "
                          "material or configuration file may have; measured series belong in CSV files",
                          file=str(path))
    try:
        data = yaml.load(path.read_text(), Loader=_SafeLoader)  # noqa: S506 - a SafeLoader subclass
    except _Refused as exc:
        raise ConfigError(exc.message, file=str(path), key=exc.key) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"not valid YAML: {exc}", file=str(path)) from None
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping at the top level, got {type(data).__name__}", file=str(path))
    return data


def _apply_defaults(data: dict, schema: dict) -> None:
    """Fill ``default`` values of the schema into ``data`` in place (objects only, recursively)."""
    for key, sub in schema.get("properties", {}).items():
        if key not in data and "default" in sub:
            data[key] = copy.deepcopy(sub["default"])
        if isinstance(data.get(key), dict) and sub.get("type") == "object":
            _apply_defaults(data[key], sub)


def validate(data: dict, schema_name: str, file: str | None = None) -> dict:
    """Validate ``data`` against a packaged schema and fill in defaults.

    Parameters
    ----------
    data : dict
        Parsed configuration.
    schema_name : str
        ``material``, ``case`` (files under ``src/sintercal/schemas/``).
    file : str, optional
        Source file, for error messages.

    Returns
    -------
    dict
        A deep copy of ``data`` with schema defaults applied.
    """
    schema = _schema(schema_name)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.path))))
    if errors:
        err = errors[0]
        key = ".".join(str(p) for p in err.absolute_path) or None
        message = err.message
        if err.validator == "additionalProperties":
            extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
            allowed = ", ".join(sorted(err.schema.get("properties", {})))
            key = ".".join([*(str(p) for p in err.absolute_path), extra[0]]) if extra else key
            message = f"unknown key {extra[0]!r}; allowed keys here: {allowed}" if extra else message
            raise ConfigError(message, file=file, key=key)
        expected = err.schema.get("description")
        if expected:
            message = f"{message} (expected: {expected})"
        value = err.instance if not isinstance(err.instance, (dict, list)) else None
        raise ConfigError(message, file=file, key=key, value=value)
    out = copy.deepcopy(data)
    _apply_defaults(out, schema)
    return out


#: Where a short material name is looked up when no directory is given: ``config/materials`` of
#: the working directory (the project's own ``config/``, never the installed package's).
MATERIALS_DIR = Path("config") / "materials"


def is_path(name_or_path: str | os.PathLike) -> bool:
    p = Path(name_or_path)
    return p.suffix in (".yaml", ".yml") or len(p.parts) > 1


def material_path(name_or_path: str | os.PathLike, materials_dir: str | os.PathLike | None = None) -> Path:
    """The YAML file of a material given by short name (``ps``) or path.

    Parameters
    ----------
    name_or_path : str or path-like
        A short name, looked up as ``<materials_dir>/<name>.yaml``, or a path to a YAML file
        (used as given: relative paths are relative to the working directory).
    materials_dir : path-like, optional
        Directory of the material files; default :data:`MATERIALS_DIR` of the working directory.

    Raises
    ------
    ConfigError
        For a short name without a file in ``materials_dir`` (the message lists the known names).
    """
    if is_path(name_or_path):
        return Path(name_or_path)
    folder = Path(MATERIALS_DIR if materials_dir is None else materials_dir)
    candidate = folder / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = sorted(q.stem for q in folder.glob("*.yaml"))
        raise ConfigError(f"unknown material {str(name_or_path)!r}; known in {folder}: {', '.join(known) or 'none'}",
                          file=str(folder))
    return candidate


def load_material(name_or_path: str | os.PathLike, materials_dir: str | os.PathLike | None = None) -> dict:
    """Load and validate a material, by short name (``pa12``, ``ps``) or YAML path.

    Parameters
    ----------
    name_or_path, materials_dir
        As :func:`material_path`. A case file's ``material: ps`` is
        ``<case dir>/../materials/ps.yaml`` (:func:`sintercal.config.case.load_case` passes that
        directory).

    Returns
    -------
    dict
        The material with schema defaults filled in, plus ``source_file``. Values are SI except the
        ``*_C`` temperatures (degC); ``melting_temperature_K`` is added.

    Raises
    ------
    ConfigError
        Naming the file, key and value of anything outside the schema's physical bounds
        (``src/sintercal/schemas/material.schema.json``: positive radius, density, ...).
    """
    path = material_path(name_or_path, materials_dir)
    data = validate(load_yaml(path), "material", file=str(path))
    data["source_file"] = str(path)
    data["melting_temperature_K"] = data["melting_temperature_C"] + 273.15
    return data
