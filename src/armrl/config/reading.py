"""Reading a config: TOML files, ``--set key=value`` overrides, validation into a model and
its failure as one ``ConfigError``."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from armrl.config.base import FieldError, _Model
from armrl.config.families import FAMILIES, family_model
from armrl.config.presets import config_path
from armrl.errors import ConfigError


def load_any(path: str | Path | None, overrides: list[str] | None = None, default=None):
    """A config of whichever family its ``family`` field names (``default`` where it has none)."""
    data = read_toml(config_path(path)) if path is not None else {}
    data = apply_overrides(data, overrides or [])
    family = data.get("family", default)
    if family is None:
        raise ConfigError(
            "family",
            None,
            'the config names no family; add family = "..." ('
            + ", ".join(sorted(m.model_fields["family"].default for m in FAMILIES))
            + ")",
        )
    return load_dict(family_model(family), data)


def _format_error(err: ValidationError) -> ConfigError:
    errors = err.errors()

    def scalar_branch(part) -> bool:  # a union's number or literal alternative
        return str(part) in ("float", "int", "str") or str(part).startswith("literal[")

    # A table given for a "number or table" field: the table's error, not the number's.
    first = next(
        (
            e
            for e in errors
            if not (e["loc"] and scalar_branch(e["loc"][-1]) and isinstance(e["input"], dict))
        ),
        errors[0],
    )
    parts = [str(p) for p in first["loc"]]
    if parts and scalar_branch(parts[-1]):
        parts = parts[:-1]
    parts = [p for p in parts if not p.startswith("tagged-union[")]
    cause = first.get("ctx", {}).get("error")
    if isinstance(cause, FieldError):
        return ConfigError(".".join([*parts, cause.field]), cause.value, cause.allowed)
    field = ".".join(parts) or "config"
    message = first["msg"]
    return ConfigError(field, first.get("input"), message[:1].lower() + message[1:])


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, quoted strings, arrays) or a bare word."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.sub=value`` overrides to a nested dict (a new dict; the input is untouched)."""
    import copy

    data = copy.deepcopy(data)
    for item in overrides:
        key, sep, text = item.partition("=")
        parts = key.strip().split(".")
        if not sep or not all(parts):
            raise ConfigError("--set", item, "expected key=value, e.g. arm.m_load=3")
        node = data
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(key, item, f"{part!r} is a value, not a section")
            node = child
        node[parts[-1]] = parse_value(text.strip())
    return data


def load_table(
    model: type[_Model], data: dict[str, Any], overrides: list[str], table: str
) -> _Model:
    """``model``, a config's ``[table]`` (e.g. ``task``), from ``data`` changed by overrides of
    its fields, each ``key=value`` or ``table.key=value`` (the same field). A ``ConfigError``
    names its field as the user wrote it: with ``table.`` where the last override that set it
    (or a field above or below it) had it, or, for a field no override set, where any did."""
    prefix = f"{table}."
    applied, had_prefix, written = [], [], {}
    for item in overrides:
        key, sep, text = item.partition("=")
        bare = key.strip().removeprefix(prefix)
        had_prefix.append(bool(sep and bare) and key.strip().startswith(prefix))
        applied.append(f"{bare}{sep}{text}" if had_prefix[-1] else item)
        written[applied[-1]] = item
    try:
        return load_dict(model, apply_overrides(data, applied))
    except ConfigError as err:
        field = str(err.field)
        if field != "--set":
            keys = [a.partition("=")[0].strip() for a in applied]
            setting = [
                had
                for k, had in zip(keys, had_prefix, strict=True)
                if k == field or field.startswith(f"{k}.") or k.startswith(f"{field}.")
            ]
            if setting[-1] if setting else any(had_prefix):
                field = prefix + field
        value = written.get(err.value, err.value) if isinstance(err.value, str) else err.value
        raise ConfigError(field, value, err.allowed) from None


def read_toml(path: str | Path, field: str = "--config") -> dict[str, Any]:
    """The TOML file ``path``; ``ConfigError`` naming ``field`` (the option that named the file)
    if it is missing, unreadable, not UTF-8 or not TOML."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(field, str(path), "file not found") from None
    except OSError as exc:
        raise ConfigError(field, str(path), f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(field, str(path), f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            field, str(path), f"not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None


def load(
    model: type[_Model], path: str | Path | None = None, overrides: list[str] | None = None
) -> _Model:
    """Build ``model`` from an optional TOML file or preset name plus overrides; raise
    ``ConfigError`` if bad."""
    data = read_toml(config_path(path)) if path is not None else {}
    return load_dict(model, apply_overrides(data, overrides or []))


def load_dict(model: type[_Model], data: object) -> _Model:
    """Validate already-parsed data; any failure becomes one ``ConfigError``."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise _format_error(err) from None
