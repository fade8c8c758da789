"""Writing a config: the resolved TOML saved in every run directory."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel


def to_toml(config: BaseModel) -> str:
    """Serialise a config as TOML (for the resolved config saved in every run directory)."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []

    def scalar(value: Any) -> str:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, str):
            return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(value, (list, tuple)):
            return "[" + ", ".join(scalar(v) for v in value) + "]"
        if isinstance(value, dict):
            items = (f"{k} = {scalar(v)}" for k, v in value.items() if v is not None)
            return "{" + ", ".join(items) + "}"
        return repr(value)

    for key, value in config.model_dump().items():
        if isinstance(value, dict):
            tables.append((key, value))
        elif value is not None:
            lines.append(f"{key} = {scalar(value)}")
    for name, table in tables:
        lines.append(f"\n[{name}]")
        lines.extend(f"{k} = {scalar(v)}" for k, v in table.items() if v is not None)
    return "\n".join(lines).lstrip("\n") + "\n"
