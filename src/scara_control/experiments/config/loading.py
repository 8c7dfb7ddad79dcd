"""Loading experiments: from a file, from TOML text, or from the package presets; and the example.

:data:`PRESETS` are the experiment files shipped in ``experiments/presets/`` (the thesis's
experiments); :data:`EXAMPLE_CONFIG` is what ``scara init`` writes (``experiments/templates/``).
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scara_control.experiments.config.experiment import Experiment, build_experiment
from scara_control.experiments.config.overrides import apply_overrides
from scara_control.experiments.config.schema import ConfigError, parse_toml, suggest

__all__ = ["EXAMPLE_CONFIG", "PRESETS", "load_config", "load_config_text", "load_preset", "preset_text",
           "read_config_file"]

_PACKAGE = "scara_control.experiments"


def load_config_text(text: str, source: str = "<string>", *, overrides: Mapping[str, Any] | None = None,
                     default_name: str = "experiment") -> Experiment:
    """Build an :class:`Experiment` from TOML text (``source`` names it in error messages)."""
    raw = parse_toml(text, source)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return build_experiment(raw, source=source, default_name=default_name)


def read_config_file(path: str | Path) -> str:
    """The text of a config file, or one ConfigError naming the file (missing, a directory,
    unreadable, not UTF-8)."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{source}: is a directory, not a config file") from None
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read the file ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{source}: not a UTF-8 text file (byte {exc.start})") from None


def load_config(path: str | Path, *, overrides: Mapping[str, Any] | None = None) -> Experiment:
    """Read and build the experiment in the TOML file ``path`` (default name: the file's stem)."""
    return load_config_text(read_config_file(path), str(path), overrides=overrides, default_name=Path(path).stem)


def _preset_files() -> dict[str, Any]:
    folder = importlib.resources.files(_PACKAGE).joinpath("presets")
    return {f.name[:-5]: f for f in folder.iterdir() if f.name.endswith(".toml")}


PRESETS: tuple[str, ...] = tuple(sorted(_preset_files()))
"""Names of the package presets (``src/scara_control/experiments/presets/*.toml``)."""


def preset_text(name: str) -> str:
    """The TOML text of the package preset ``name``."""
    files = _preset_files()
    if name not in files:
        raise ConfigError(f"unknown preset {name!r}{suggest(name, files)}; available: {', '.join(sorted(files))}")
    return files[name].read_text(encoding="utf-8")


def load_preset(name: str, *, overrides: Mapping[str, Any] | None = None) -> Experiment:
    """One of the package presets (:data:`PRESETS`), e.g. ``load_preset("thesis-offset")``."""
    return load_config_text(preset_text(name), f"preset:{name}", overrides=overrides, default_name=name)


EXAMPLE_CONFIG = importlib.resources.files(_PACKAGE).joinpath("templates", "example.toml").read_text(encoding="utf-8")
"""The commented example experiment that ``scara init`` writes (loadable as is);
``experiments/templates/example.toml`` in the package."""
