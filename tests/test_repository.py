"""The repository stands alone: its tracked files point only to files a clone has.

armrl's reading of the paper lives in docs/paper-readings.md. No tracked file may send the
reader to a document outside the repository (the working notes it was written from), and every
``docs/<file>.md`` path a tracked file names must exist, as must the section a pointer names.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Written in two parts so that this file does not match itself.
OUTSIDE = ("SP" + "EC.md", "../" + "shared")
#: The document's bare name as a word (its possessive, or followed by a colon); the
#: ``_SPECS`` table of ``armrl.envs`` is not a match.
OUTSIDE_WORD = re.compile(r"\b" + "SP" + r"EC\b")

DOC_PATH = re.compile(r"(?<![\w./-])docs/[\w./-]*?\.md\b")
#: A pointer to a section: ``docs/<file>.md, "Section"``, ``docs/<file>.md ("Section")``, and
#: the reverse forms ``"Section" (docs/<file>.md)`` and ``"Section" in docs/<file>.md``
#: (backticks allowed around the path).
SECTION_AFTER = re.compile(r"(docs/[\w./-]+?\.md)`?\)?(?:,\s*|\s+\()\"([A-Z0-9][^\"]*)\"")
SECTION_BEFORE = re.compile(r"\"([A-Z0-9][^\"]*)\"\s+(?:\(|in\s+)`?(docs/[\w./-]+?\.md)")
#: A line break with the indentation and comment marks that continue the text on the next line.
CONTINUATION = re.compile(r"\s*\n\s*(?:#+:?\s*)?")


def _tracked_text_files() -> dict[str, str]:
    """Every tracked file's text, by its path. Skipped, and why: binary files (a NUL byte: the
    figures and animations), which hold no pointers a reader follows; a tracked symlink to a
    folder, whose files are tracked under their own paths. A symlink to a file is read through."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are what this test reads")
    listing = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.decode()
    texts = {}
    for name in filter(None, listing.split("\0")):
        path = ROOT / name
        if path.is_dir():
            continue
        data = path.read_bytes()  # a tracked file that is missing fails here, loudly
        if b"\0" in data:
            continue
        texts[name] = data.decode("utf-8", errors="replace")
    assert texts, "git ls-files listed no text files"
    return texts


def _headings(path: Path) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    return [line.lstrip("#").strip() for line in lines if line.startswith("#")]


def _names_heading(name: str, headings: list[str]) -> bool:
    """``name`` is a heading, or one with a parenthesis or a colon after it."""
    return any(h == name or h.startswith((f"{name} (", f"{name}:")) for h in headings)


def _outside(texts: dict[str, str]) -> list[str]:
    """Each line that points outside the repository, as ``path:line: text``."""
    found = []
    for name, text in texts.items():
        for number, line in enumerate(text.splitlines(), 1):
            if any(s in line for s in OUTSIDE) or OUTSIDE_WORD.search(line):
                found.append(f"{name}:{number}: {line.strip()}")
    return found


def _dangling(texts: dict[str, str]) -> tuple[list[str], list[str]]:
    """The ``docs/<file>.md`` paths that are no file, and the section pointers that name no
    heading of their file."""
    missing, sections = [], []
    for name, text in texts.items():
        for match in DOC_PATH.finditer(text):
            if not (ROOT / match.group()).is_file():
                missing.append(f"{name}: {match.group()}")
        joined = CONTINUATION.sub(" ", text)
        pointers = [m.groups() for m in SECTION_AFTER.finditer(joined)]
        pointers += [m.groups()[::-1] for m in SECTION_BEFORE.finditer(joined)]
        for doc, section in pointers:
            target = ROOT / doc
            if target.is_file() and not _names_heading(section, _headings(target)):
                sections.append(f'{name}: {doc}, "{section}"')
    return missing, sections


def test_no_tracked_file_points_outside_the_repository():
    found = _outside(_tracked_text_files())
    assert not found, "point to docs/paper-readings.md instead:\n" + "\n".join(found)


def test_every_docs_path_exists_and_every_named_section_too():
    texts = _tracked_text_files()
    missing, sections = _dangling(texts)
    assert not missing, "no such file:\n" + "\n".join(missing)
    assert not sections, "no such section:\n" + "\n".join(sections)
    assert any("docs/paper-readings.md" in text for text in texts.values())


def test_the_checks_can_fail():
    """Each check finds what it looks for, so that a pass means something. The bad pointers
    are built from parts, so that this file itself holds none."""
    readings, nowhere = "docs/" + "paper-readings.md", "docs/" + "nowhere.md"
    bad = {
        "a.py": "the " + "SP" + "EC's design, and " + "../" + "shared/x",
        "b.md": f'see {nowhere}; ({readings},\n    # "No such section")',
        "c.md": f'"Surface placement" in {readings}; {readings}, "Eq. 17\'s min"',
    }
    assert _outside(bad) == [f"a.py:1: {bad['a.py']}"]
    assert not _outside({"d.py": "_SPECS = {}"})
    missing, sections = _dangling(bad)
    assert missing == [f"b.md: {nowhere}"]
    assert sections == [f'b.md: {readings}, "No such section"']
