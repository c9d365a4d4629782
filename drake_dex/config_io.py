"""Loading dataclass configs from YAML: a file first, then YAML overrides; unknown keys are
errors (Drake's `yaml_load_typed`)."""

from pathlib import Path
from typing import TypeVar

from pydrake.common.yaml import yaml_load_typed

ConfigT = TypeVar("ConfigT")


def load_config(
    schema: type[ConfigT], path: Path | str | None, overrides: str | None, what: str
) -> ConfigT:
    """`schema()` updated from the YAML file at `path` (if given), then from `overrides`.

    Args:
        schema: The config dataclass.
        path: A YAML file, or None for the defaults.
        overrides: YAML text applied last, or None.
        what: What the file is, for the error message ("station config").
    """
    config = schema()
    if path is not None:
        if not Path(path).is_file():
            raise FileNotFoundError(f"{what} {path} not found")
        config = yaml_load_typed(schema=schema, filename=str(path), defaults=config)
    if overrides:
        config = yaml_load_typed(schema=schema, data=overrides, defaults=config)
    return config
