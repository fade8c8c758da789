"""Run directories and atomic file writes: a crash never leaves a half-written file."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp creates 0600; results are meant to be shared
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike[str], obj: object) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def make_folder(path: str | os.PathLike[str], field: str) -> Path:
    """The folder ``path``, made with its parents where missing; ``ConfigError`` naming
    ``field`` (the option that named it) where it is a file or cannot be made."""
    from armrl.errors import ConfigError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(field, str(path), "is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(field, str(path), f"cannot write there ({exc.strerror})") from None
    return path


#: How a JSON value that is no object is named (``read_summary``'s refusal).
_JSON_KINDS = {list: "a JSON array", str: "a JSON string", bool: "a boolean", type(None): "null"}


def read_summary(run: str | os.PathLike[str], field: str = "RUN") -> dict:
    """The JSON object in the run folder's summary.json; ``ConfigError`` naming ``field`` and
    the folder, saying what is wrong with the file: missing, unreadable, not UTF-8 text, not
    JSON, or not an object."""
    from armrl.errors import ConfigError

    def damaged(what: str) -> ConfigError:
        return ConfigError(field, str(run), what)

    try:
        summary = json.loads((Path(run) / "summary.json").read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise damaged("has no summary.json") from None
    except OSError as exc:
        raise damaged(f"cannot read summary.json ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise damaged(f"summary.json is not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except json.JSONDecodeError as exc:
        what = f"{exc.msg[:1].lower()}{exc.msg[1:]} at line {exc.lineno} column {exc.colno}"
        raise damaged(f"summary.json is not JSON ({what})") from None
    if not isinstance(summary, dict):
        kind = _JSON_KINDS.get(type(summary), "a number")
        raise damaged(f"summary.json holds {kind}, not an object")
    return summary


def write_csv(
    path: str | os.PathLike[str], columns: Mapping[str, Sequence[float]], precision: int = 9
) -> Path:
    """Write equal-length columns as CSV (header = the column names, units in brackets)."""
    names = list(columns)
    lengths = {len(columns[n]) for n in names}
    if len(lengths) > 1:
        raise ValueError(f"columns: unequal lengths {sorted(lengths)}")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    for row in zip(*(columns[n] for n in names), strict=True):
        writer.writerow([f"{float(v):.{precision}g}" for v in row])
    return atomic_write_text(path, buffer.getvalue())


def save_figure(fig: object, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically as PNG, then close it (pyplot keeps figures open)."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return atomic_write_bytes(path, buffer.getvalue())


def save_traces(path: str | os.PathLike[str], traces: Mapping[str, Mapping[str, object]]) -> Path:
    """Save named traces (e.g. the best and last trial) as one .npz, keys ``name/field``."""
    import numpy as np

    buffer = io.BytesIO()
    flat = {f"{name}/{key}": np.asarray(v) for name, tr in traces.items() for key, v in tr.items()}
    np.savez_compressed(buffer, **flat)
    return atomic_write_bytes(path, buffer.getvalue())


def load_traces(path: str | os.PathLike[str]) -> dict[str, dict[str, object]]:
    """Inverse of ``save_traces``; a missing or corrupt file raises ``ConfigError``."""
    import zipfile

    import numpy as np

    from armrl.errors import ConfigError

    try:
        with np.load(path, allow_pickle=False) as data:
            out: dict[str, dict[str, object]] = {}
            for key in data.files:
                name, _, field = key.partition("/")
                out.setdefault(name, {})[field] = data[key]
            return out
    except FileNotFoundError:
        raise ConfigError(
            "RUN", str(path), "has no traces.npz (not a force-tracking run?)"
        ) from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ConfigError(
            "RUN", str(path), f"traces.npz is unreadable or corrupt ({exc})"
        ) from None


#: Version of the checkpoint layout; a checkpoint of another version is refused.
CHECKPOINT_SCHEMA = 1


def save_checkpoint(
    path: str | os.PathLike[str], state: object, meta: Mapping[str, object]
) -> Path:
    """Write a pytree of arrays (JAX keys included) atomically, with the schema version, the
    tree structure and a SHA-256 of the array bytes."""
    import hashlib

    import jax
    import numpy as np

    leaves, treedef = jax.tree.flatten(state)
    arrays, kinds = [], []
    for leaf in leaves:
        if jax.dtypes.issubdtype(getattr(leaf, "dtype", None), jax.dtypes.prng_key):
            arrays.append(np.asarray(jax.random.key_data(leaf)))
            kinds.append("key")
        else:
            arrays.append(np.asarray(leaf))
            kinds.append("array")
    digest = hashlib.sha256()
    for a in arrays:
        digest.update(np.ascontiguousarray(a).tobytes())
    header = {
        "schema": CHECKPOINT_SCHEMA,
        "treedef": str(treedef),
        "kinds": kinds,
        "sha256": digest.hexdigest(),
        "meta": dict(meta),
    }
    buffer = io.BytesIO()
    np.savez(
        buffer,
        header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        **{f"leaf{i}": a for i, a in enumerate(arrays)},
    )
    return atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: str | os.PathLike[str], template: object) -> tuple[object, dict]:
    """Read a checkpoint into the structure of ``template``; any damage raises ``ConfigError``
    (missing, truncated or corrupted file, other schema version, other structure, bad hash)."""
    import hashlib
    import zipfile

    import jax
    import numpy as np

    from armrl.errors import ConfigError

    name = str(path)
    #: how to go on from a damaged checkpoint (the engine starts a part without one afresh)
    again = "; delete it and resume to train its part again from the start"
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(bytes(data["header"]).decode())
            if not isinstance(header, dict):
                raise ValueError("its header is not a JSON object")
            arrays = [data[f"leaf{i}"] for i in range(len(header["kinds"]))]
    except FileNotFoundError:
        raise ConfigError("checkpoint", name, "file not found") from None
    except (OSError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        raise ConfigError("checkpoint", name, f"truncated or corrupted ({exc}){again}") from None
    if header.get("schema") != CHECKPOINT_SCHEMA:
        raise ConfigError(
            "checkpoint",
            name,
            f"schema {header.get('schema')!r}; this armrl reads schema {CHECKPOINT_SCHEMA}",
        )
    missing = sorted({"treedef", "sha256", "meta"} - header.keys())
    if missing:
        raise ConfigError("checkpoint", name, f"corrupted (no {', '.join(missing)}){again}")
    digest = hashlib.sha256()
    for a in arrays:
        digest.update(np.ascontiguousarray(a).tobytes())
    if digest.hexdigest() != header["sha256"]:
        raise ConfigError("checkpoint", name, f"hash mismatch: the file is corrupted{again}")
    leaves, treedef = jax.tree.flatten(template)
    if str(treedef) != header["treedef"] or len(leaves) != len(arrays):
        raise ConfigError("checkpoint", name, "written for another configuration")
    restored = [
        jax.random.wrap_key_data(a) if kind == "key" else a
        for a, kind in zip(arrays, header["kinds"], strict=True)
    ]
    return jax.tree.unflatten(treedef, restored), header["meta"]


def checkpoint_meta(path: str | os.PathLike[str]) -> dict:
    """The ``meta`` of a checkpoint without loading its arrays; damage raises ``ConfigError``."""
    import zipfile

    import numpy as np

    from armrl.errors import ConfigError

    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(bytes(data["header"]).decode())["meta"]
    except FileNotFoundError:
        raise ConfigError("checkpoint", str(path), "file not found") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ConfigError("checkpoint", str(path), f"truncated or corrupted ({exc})") from None


def environment() -> dict[str, object]:
    """What the numbers of a run depend on besides its config: versions, float width, and
    whether XLA compiled each loop as one function (``armrl.xla``: results differ in the last
    bits without it)."""
    import jax

    from armrl import __version__, xla

    return {
        "armrl": __version__,
        "jax": jax.__version__,
        "x64": bool(jax.config.read("jax_enable_x64")),
        "xla_loops_as_one_function": xla.active(),
        "cpu_devices": len(jax.devices("cpu")),  #: training's groups run on these at once
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
    }


def write_run(out: Path | str, config, summary: Mapping) -> dict[str, Path]:
    """Create a run folder and write its resolved ``config.toml`` and ``summary.json``
    (atomically, with ``environment()`` added); return their paths under "config" and
    "summary"."""
    from armrl.config import to_toml

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return {
        "config": atomic_write_text(out / "config.toml", to_toml(config)),
        "summary": write_json(out / "summary.json", {**summary, "environment": environment()}),
    }
