"""The named presets (``src/armrl/presets/*.toml``; configs/ links to them) and how
``--config NAME|FILE`` finds one."""

from __future__ import annotations

from pathlib import Path

from armrl.errors import ConfigError

PRESETS = Path(__file__).parent.parent / "presets"  #: the named presets (configs/ links to them)


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESETS.glob("*.toml"))


def preset_path(name: str) -> Path:
    """The file of a named preset, e.g. ``force-td``; ``ConfigError`` if unknown."""
    path = PRESETS / f"{name}.toml"
    if not path.is_file():
        raise ConfigError("preset", name, f"allowed: {', '.join(preset_names())}")
    return path


def config_path(text: str | Path) -> Path:
    """``--config NAME|FILE``: an existing file, else a preset name (``force-td``), else an
    error naming both."""
    path = Path(text)
    if path.is_file():
        return path
    name = path.stem if path.suffix == ".toml" and path.parent.name == "configs" else str(text)
    if (PRESETS / f"{name}.toml").is_file():
        return preset_path(name)
    if "/" in str(text) or str(text).endswith(".toml"):
        raise ConfigError("--config", str(text), "file not found")
    raise ConfigError(
        "--config", str(text), f"no such preset (presets: {', '.join(preset_names())})"
    )
