"""numba's on-disk cache of a kernel is invalidated by a change to the kernel's own file only.
A file whose cached kernels compile in another file's numba functions or constants records
those files' digest (``KERNEL_DIGEST``): a change there must change this digest, which changes
the file and so its cache. Checked here: every digest is its sources', and every file a kernel
module imports from ``armrl.realtime`` is among its sources, with that file's own sources."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import armrl
from armrl import realtime

PACKAGE = Path(armrl.__file__).resolve().parent
KERNEL_MODULES = [
    "armrl.realtime.policy",
    "armrl.realtime.td_force",
    "armrl.realtime.arm_kernel",
    "armrl.realtime.tracking",
]


def _realtime_imports(path: Path) -> set[str]:
    """The files of ``armrl.realtime`` that ``path`` imports at its top level."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
                rel = name.removeprefix("armrl.").replace(".", "/") + ".py"
                if name.startswith("armrl.realtime.") and (PACKAGE / rel).is_file():
                    out.add(rel)
    return out


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_the_recorded_digest_is_the_sources_digest(name):
    module = importlib.import_module(name)
    assert module.KERNEL_DIGEST == realtime.kernel_sources(module.KERNEL_SOURCES), (
        f"{name}: the files its kernels use changed; set KERNEL_DIGEST = "
        f"{realtime.kernel_sources(module.KERNEL_SOURCES)!r}"
    )


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_every_numba_file_it_imports_is_among_its_sources(name):
    module = importlib.import_module(name)
    own = Path(module.__file__).resolve().relative_to(PACKAGE).as_posix()
    sources = set(module.KERNEL_SOURCES)
    for rel in _realtime_imports(PACKAGE / own):
        if "njit" not in (PACKAGE / rel).read_text():
            continue
        assert rel in sources, f"{name} compiles in {rel}: list it in KERNEL_SOURCES"
        dep = importlib.import_module("armrl." + rel.removesuffix(".py").replace("/", "."))
        assert set(getattr(dep, "KERNEL_SOURCES", ())) <= sources, (
            f"{name}: list {rel}'s own KERNEL_SOURCES too"
        )


def test_a_changed_source_changes_the_digest(tmp_path, monkeypatch):
    """The digest reads the files' bytes (an independent path: two packages differing in one
    byte)."""
    for text in ("x = 1\n", "x = 2\n"):
        (tmp_path / "armrl").mkdir(exist_ok=True)
        (tmp_path / "armrl" / "k.py").write_text(text)
    monkeypatch.setattr(realtime, "__file__", str(tmp_path / "armrl" / "realtime" / "i.py"))
    first = realtime.kernel_sources(("k.py",))
    (tmp_path / "armrl" / "k.py").write_text("x = 3\n")
    assert realtime.kernel_sources(("k.py",)) != first
