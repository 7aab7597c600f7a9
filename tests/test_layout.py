"""The code's layout: one home for each concept, imports that flow one way, and a codebase that
speaks of itself alone. Each check scans the sources, so it fails as soon as a module defines
again what has a home elsewhere."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from trackuq import CURVATURE_CLASSES
from trackuq.dynamics.indicators import CATALOGUE

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "trackuq"
SOURCES = sorted(PACKAGE.rglob("*.py"))
SCRIPTS = sorted((ROOT / "workflow" / "scripts").glob("*.py"))
RULES = sorted((ROOT / "workflow").rglob("*.smk")) + [ROOT / "Snakefile"]


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("spec", CATALOGUE, ids=lambda s: s.label)
def test_indicator_catalogue_has_one_home(spec):
    """No module but the catalogue's spells out what an indicator is or which unit it has."""
    home = PACKAGE / "dynamics" / "indicators.py"
    for path in SOURCES + SCRIPTS:
        if path == home:
            continue
        text = path.read_text()
        for literal in (spec.description, spec.name):
            assert literal not in text, (
                f"{_rel(path)} repeats {literal!r} of the indicator catalogue")


def test_indicator_labels_and_units_are_not_rebuilt():
    """Labels c1..c9 and the units come from the catalogue, not from range(1, 10) or literals."""
    patterns = [r'range\(1,\s*10\)', r'f"c\{j\}"', r"\(\"m/s\^2\",\)\s*\*", r"\(\"N\",\)\s*\*"]
    home = PACKAGE / "dynamics" / "indicators.py"
    for path in SOURCES + SCRIPTS:
        if path == home:
            continue
        text = path.read_text()
        for pat in patterns:
            assert not re.search(pat, text), (
                f"{_rel(path)} builds indicator labels or units ({pat})")


def test_curvature_classes_have_one_home():
    listing = re.compile(r"[\"']curve_entrance[\"']\s*,\s*[\"']curve_exit[\"']")
    for path in SOURCES + SCRIPTS + RULES:
        if path == PACKAGE / "__init__.py":
            continue
        assert not listing.search(path.read_text()), (
            f"{_rel(path)} lists the curvature classes; use trackuq.CURVATURE_CLASSES "
            f"{CURVATURE_CLASSES}")


def _package_imports(path: Path):
    """(line, absolute module name, inside a function) of every import of trackuq itself."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    package = parts if path.name == "__init__.py" else parts[:-1]
    tree = ast.parse(path.read_text())
    in_function = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            in_function.update(id(sub) for sub in ast.walk(node) if sub is not node)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name == "trackuq" or name.startswith("trackuq."):
                yield node.lineno, name, id(node) in in_function
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("trackuq"):
                    yield node.lineno, alias.name, id(node) in in_function


#: The model package may use the package's vocabulary (trackuq: channels, classes) and its
#: error type, nothing that uses the model.
VEHICLE_MAY_IMPORT = ("trackuq", "trackuq.errors")


def test_vehicle_model_imports_nothing_above_it():
    for path in sorted((PACKAGE / "vehicle").rglob("*.py")):
        for line, name, _ in _package_imports(path):
            inside = name == "trackuq.vehicle" or name.startswith("trackuq.vehicle.")
            assert inside or name in VEHICLE_MAY_IMPORT, (
                f"{_rel(path)}:{line} imports {name}: trackuq.vehicle must not depend on what uses "
                "it")


#: Imports made inside functions, each with its reason.
DEFERRED_IMPORTS = {
    # `trackuq --help` and argument errors must not wait for Exudyn, numba and the model build
    "src/trackuq/cli/simulate.py",
    # the jobs that only read chunks (aggregation, the report, the workflow's parse) must not
    # import Exudyn and numba: the train is imported where a simulator is made
    "src/trackuq/dynamics/monte_carlo.py",
    # read while the workflow is parsed (the campaign's plan): the train loads where it is built
    "src/trackuq/data/synthetic_campaign.py",
    # the figures and the decisions use the 1-D estimates: numba loads with the grid KDE's kernels
    "src/trackuq/stats/kde.py",
}


def test_package_imports_at_module_level():
    for path in SOURCES:
        if _rel(path) in DEFERRED_IMPORTS:
            continue
        for line, name, inside in _package_imports(path):
            assert not inside, f"{_rel(path)}:{line} imports {name} inside a function"


def test_speaks_of_itself_alone():
    outside = re.compile(r"DESIGN\.md|\bspikes?\b|\bissue [0-9]+|\bcolleague|/work/shared")
    files = SOURCES + SCRIPTS + RULES + sorted((ROOT / "tests").glob("*.py"))
    files += sorted((ROOT / "config").rglob("*.yaml")) + [ROOT / "README.md"]
    files += sorted((ROOT / "docs").rglob("*.md"))
    files += sorted((ROOT / "workflow" / "report").glob("*"))
    for path in files:
        if path == Path(__file__).resolve():
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            assert not outside.search(line), (
                f"{_rel(path)}:{n} names something outside the repository")


#: The stage packages from the ground up: each may import the package's base modules (the
#: vocabulary in trackuq/__init__.py, errors, io, seeds, settings, workflow), itself, and the
#: stages below it, never one above (the model does not import what uses it).
STAGES = ("stats", "vehicle", "dynamics", "data", "track_model", "output_noise", "decisions",
          "calibration", "report", "cli")
BASE_MODULES = ("trackuq", "trackuq.errors", "trackuq.io", "trackuq.seeds", "trackuq.settings",
                "trackuq.workflow")
MAX_TOP_LEVEL_MODULES = 12


def _stage_of(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else None


def test_stages_import_downwards_only():
    for path in SOURCES:
        rel = path.relative_to(PACKAGE)
        own = rel.parts[0] if len(rel.parts) > 1 else None
        for line, name, _ in _package_imports(path):
            if name in BASE_MODULES:
                continue
            stage = _stage_of(name)
            assert stage is not None, f"{_rel(path)}:{line} imports {name}, which is in no stage"
            if own is None:
                raise AssertionError(f"{_rel(path)}:{line}: a base module imports the stage {name}")
            assert STAGES.index(stage) <= STAGES.index(own), (
                f"{_rel(path)}:{line} imports {name}: the stage {own} must not depend on {stage}, "
                f"which uses it")


def test_top_level_stays_small():
    modules = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(modules) <= MAX_TOP_LEVEL_MODULES, f"{len(modules)} top-level modules: {modules}"
    folders = sorted(p.name for p in PACKAGE.iterdir()
                     if p.is_dir() and (p / "__init__.py").exists())
    assert set(folders) == set(STAGES), f"stage packages {folders} != {sorted(STAGES)}"
