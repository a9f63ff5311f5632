"""The code's layout rules (docs/architecture.md), checked on envlight/'s own source.

A function over :data:`MAX_FUNCTION_LINES` or a module over :data:`MAX_MODULE_LINES` is one
to split along a seam; a comment naming an issue number belongs in CHANGES.md; a layer
imports only the layers below it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "envlight"
#: generated (``python -m envlight.cli.helptext``): data, not code
GENERATED = {PACKAGE / "_helptexts.py"}
SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if p not in GENERATED)
MAX_FUNCTION_LINES = 100
MAX_MODULE_LINES = 700
#: "issue 17", "task #3", "(#12)", "issue-2 contract": this project's history, not a reason
#: (another project's report, cited as ``owner/repo#N``, is a reference and allowed)
ISSUE_REFERENCE = re.compile(r"\b(issue|task)[\s#-]*\d+|(?<![\w/])#\d+\b", re.IGNORECASE)
#: a machine timing ("took 3 s", "43 ms", "8 µs", "4× faster", "1.4-2.3x slower", "measured
#: once"): it belongs in docs/performance.md
TIMING = re.compile(r"\b\d+(\.\d+)?\s?(ms|µs|us)\b|\btook\s+[\d.]+\s?(s|min)\b|\b[\d.]+\s?s\b (before|after|against)|measured once"
                    r"|\d(\.\d+)?\s?[x×]\s+(faster|slower)", re.IGNORECASE)
#: layer → the layers it may import at module level (docs/architecture.md's picture)
LOWER = {"cli": {"cli", "jobs", "batch", "stages", "io", "base"}, "batch": {"batch", "jobs", "stages", "io", "base"},
         "jobs": {"jobs", "stages", "io", "base"}, "stages": {"stages", "io", "base"}, "io": {"io", "base"}, "base": {"base"}}
BASE = {"__init__", "__main__", "errors", "limits", "frame", "transfer", "heap", "helptext", "_helptexts"}


def _layer(module: str) -> str:
    """The layer of ``envlight.<module>``: base, io, stages, jobs, batch or cli."""
    top = module.split(".")[0]
    if top in ("cli", "jobs", "batch", "io"):
        return top
    return "base" if top in BASE else "stages"


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE).with_suffix("").parts)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_and_function_sizes(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert source.count("\n") <= MAX_MODULE_LINES, f"{path.name}: {source.count(chr(10))} lines"
    long = [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.name}: functions over {MAX_FUNCTION_LINES} lines: {long}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_comment_names_an_issue(path: Path) -> None:
    import io
    import tokenize

    tokens = tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline)
    hits = [(t.start[0], t.string) for t in tokens if t.type in (tokenize.COMMENT, tokenize.STRING) and ISSUE_REFERENCE.search(t.string)]
    assert not hits, f"{path.name}: {hits}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_comment_quotes_a_timing(path: Path) -> None:
    import io
    import tokenize

    tokens = tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline)
    hits = [(t.start[0], TIMING.search(t.string).group()) for t in tokens if t.type in (tokenize.COMMENT, tokenize.STRING) and TIMING.search(t.string)]
    assert not hits, f"{path.name}: {hits}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_level_imports_run_down_the_layers(path: Path) -> None:
    here = _layer(_module_name(path))
    tree = ast.parse(path.read_text(encoding="utf-8"))
    upward = []
    for node in tree.body:  # module level only: an import inside a function is loaded on use
        names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else [a.name for a in getattr(node, "names", [])]
        if not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        for name in names:
            if name.startswith("envlight.") and _layer(name.removeprefix("envlight.")) not in LOWER[here]:
                upward.append(name)
    assert not upward, f"{path.name} ({here}) imports {upward}"


def test_the_rules_catch_what_they_forbid() -> None:
    assert ISSUE_REFERENCE.search("# see issue 17") and ISSUE_REFERENCE.search("(issue-2 contract)") and ISSUE_REFERENCE.search("fixed in #12")
    assert not ISSUE_REFERENCE.search("# 16 lights, eq 4.2, 3 × 3 kernel") and not ISSUE_REFERENCE.search("opencv/opencv#24966")
    assert TIMING.search("# took 3 s") and TIMING.search("5 ms for an 8K JPEG") and TIMING.search("1.5x faster, measured once")
    assert TIMING.search("36 → 8 µs a call") and TIMING.search("8 us per call") and TIMING.search("~4× faster at 8K")
    assert not TIMING.search("radiance relative to exposure time 1 s") and not TIMING.search("EV 0 = 1 s")
    assert _layer("cli.detect") == "cli" and _layer("detect") == "stages" and _layer("io.exr") == "io" and _layer("frame") == "base"
