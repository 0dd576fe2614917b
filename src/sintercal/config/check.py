"""Readable validation messages for the workflow configuration (one line per problem)."""

from __future__ import annotations

from pathlib import Path

import yaml


def config_errors(config: dict, schema_path) -> list[str]:
    """Problems of ``config`` against the JSON Schema (2020-12) in ``schema_path``.

    Returns
    -------
    list of str
        ``"key 'filter.n_sample': Additional properties are not allowed ..."`` lines; empty if
        the configuration is valid.
    """
    import jsonschema

    text = Path(str(schema_path)).read_text() if not hasattr(schema_path, "read_text") \
        else schema_path.read_text()
    schema = yaml.safe_load(text)
    validator = jsonschema.Draft202012Validator(schema)
    out = []
    for err in sorted(validator.iter_errors(config), key=lambda e: list(map(str, e.path))):
        path = ".".join(str(p) for p in err.absolute_path)
        if err.validator == "additionalProperties":
            extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
            for key in extra:
                full = f"{path}.{key}" if path else key
                known = ", ".join(sorted(err.schema.get("properties", {})))
                out.append(f"key '{full}': unknown key; known keys here: {known}")
        else:
            hint = ""
            if (err.validator == "type" and err.validator_value == "boolean" and isinstance(err.instance, str)
                    and err.instance.lower() in ("true", "false")):
                # snakemake --config reads only True and False as booleans, any other spelling as text
                hint = f" (on the command line write {err.instance.capitalize()})"
            out.append(f"key '{path or '<top level>'}': {err.message}{hint}")
    return out
