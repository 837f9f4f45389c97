"""Who may import whom (docs/architecture.md), checked on the source: every import in gcs/,
function-local ones included, and what ``gcs --help`` really loads."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.app.commands import COMMANDS

GCS = Path(__file__).resolve().parents[1] / "gcs"

#: Layer -> the layers it may import (besides itself and the package root ``gcs``).
BASE = {"errors"}
PURE = BASE | {"core"}
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "core": BASE,
    "autopilot": PURE,
    "record": PURE | {"autopilot"},
    "revise": PURE,
    "deconflict": PURE | {"autopilot"},
    # export consumes deconflict's result types (a plan is what it writes); never the reverse
    "export": PURE | {"autopilot", "deconflict"},
    # the vehicle interface both the flight logic and the simulator's in-process link speak
    "link": PURE | {"autopilot", "export"},
    "fly": PURE | {"autopilot", "record", "revise", "deconflict", "export", "link"},
    "sim": PURE | {"autopilot", "record", "revise", "deconflict", "export", "link"},
    "app": PURE | {"autopilot", "record", "revise", "deconflict", "export", "link", "fly", "sim"},
    "cli": PURE | {"app"},
}
#: Pure layers: no event loop, no vehicle link, even inside a function.
NO_IO = ("asyncio", "mavsdk")
PURE_LAYERS = ("core", "autopilot", "record", "revise", "deconflict", "export")
#: Loaded on first use only, never when a module is imported.
HEAVY = ("scipy", "matplotlib", "mavsdk")
#: May use asyncio in a pure layer: the shared clock (its virtual-time loop *is* an asyncio
#: loop, shared by fly and sim).
EVENT_LOOP_OK = {"core/clock.py"}


def layer_of(module: str) -> str | None:
    """``gcs.deconflict.detect`` -> ``deconflict``; ``gcs.cli`` -> ``cli``; None: not ours."""
    parts = module.split(".")
    if parts[0] != "gcs":
        return None
    return parts[1] if len(parts) > 1 else "root"


def module_of(path: Path) -> str:
    """``gcs/deconflict/detect.py`` -> ``gcs.deconflict.detect``; a package's ``__init__``
    -> the package."""
    parts = ("gcs", *path.relative_to(GCS).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[int, str, bool]]:
    """(line, module, at module level) for every import statement in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    me = module_of(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    top = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                names = [".".join([*base, node.module] if node.module else base)]
            else:
                names = [node.module or ""]
        else:
            continue
        out.extend((node.lineno, name, id(node) in top) for name in names)
    return out


SOURCES = sorted(GCS.rglob("*.py"))


def test_the_walk_sees_every_package():
    found = {layer_of(module_of(p)) for p in SOURCES}
    assert {"core", "record", "revise", "deconflict", "export", "fly", "sim", "app"} <= found
    assert found - {"root", "cli"} <= set(ALLOWED), "a new package needs a place in the layers"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(GCS)))
def test_imports_follow_the_layers(path):
    rel = str(path.relative_to(GCS))
    me = layer_of(module_of(path))
    bad = []
    for line, module, module_level in imports(path):
        them = layer_of(module)
        allowed = ALLOWED.get(me or "", set())
        if them not in (None, "root", me) and them not in allowed:
            bad.append(f"{rel}:{line}: {me} imports {module}")
        top = module.split(".")[0]
        if me in PURE_LAYERS and top in NO_IO and rel not in EVENT_LOOP_OK:
            bad.append(f"{rel}:{line}: pure layer {me} imports {module}")
        if module_level and top in HEAVY:
            bad.append(f"{rel}:{line}: {module} at import time (load it where it is used)")
    assert not bad, "\n".join(bad)


def test_the_checker_catches_a_local_import_across_layers(tmp_path, monkeypatch):
    fake = tmp_path / "gcs" / "deconflict" / "sneaky.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("def f():\n    from gcs.export import bundle\n    import asyncio\n")
    monkeypatch.setattr(sys.modules[__name__], "GCS", tmp_path / "gcs")
    with pytest.raises(AssertionError) as exc:
        test_imports_follow_the_layers(fake)
    assert "deconflict/sneaky.py:2: deconflict imports gcs.export" in str(exc.value)
    assert "deconflict/sneaky.py:3: pure layer deconflict imports asyncio" in str(exc.value)


def private_imports(path: Path) -> list[str]:
    """``from gcs.x import _name`` in ``path``, of a module other than its own: one line each.
    A leading underscore says "this module's own": another module that needs it needs a
    public name (dunders such as ``__version__`` are public)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    me = module_of(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        mod = node.module or ""
        if node.level:
            parts = package.split(".")[: len(package.split(".")) - node.level + 1]
            mod = ".".join([*parts, mod] if mod else parts)
        if layer_of(mod) is None or mod == me:
            continue
        out.extend(f"{path.relative_to(GCS)}:{node.lineno}: {a.name} from {mod}"
                   for a in node.names if a.name.startswith("_") and not a.name.endswith("__"))
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(GCS)))
def test_no_module_imports_another_s_private_names(path):
    bad = private_imports(path)
    assert not bad, "\n".join(bad)


def test_the_private_name_check_sees_one_across_modules(tmp_path, monkeypatch):
    fake = tmp_path / "gcs" / "deconflict" / "sneaky.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from gcs import __version__\nfrom gcs.deconflict.detect import detect\n"
                    "def f():\n    from .planner import _ranks, plan\n")
    monkeypatch.setattr(sys.modules[__name__], "GCS", tmp_path / "gcs")
    assert private_imports(fake) == ["deconflict/sneaky.py:4: _ranks from gcs.deconflict.planner"]


def _import_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (function-local and TYPE_CHECKING ones
    included; ``from gcs.pkg import mod`` imports the package and the module)."""
    mods = {module_of(p): p for p in SOURCES}
    graph: dict[str, set[str]] = {}
    for m, p in mods.items():
        if layer_of(m) != package:
            continue
        tree = ast.parse(p.read_text(encoding="utf-8"))
        base = m if p.name == "__init__.py" else m.rpartition(".")[0]
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level:
                    parts = base.split(".")[: len(base.split(".")) - node.level + 1]
                    mod = ".".join([*parts, mod] if mod else parts)
                names = [mod, *(f"{mod}.{a.name}" for a in node.names)]
            else:
                continue
            deps |= {n for n in names if n in mods and n != m and layer_of(n) == package}
        graph[m] = deps
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph`` (its strongly connected parts of two or more)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_simulator_has_no_import_circle():
    # no module of gcs.sim imports one that imports it back, directly or through others
    assert _circles(_import_graph("sim")) == []


#: The simulator flies by its own control laws: a test that flies an exported mission on it
#: checks the planner against code it does not share. These are the planner's motion model.
PLANNER_MOTION = ("gcs.core.motion", "gcs.core.scurve")


def _imported_names(path: Path) -> list[tuple[int, str]]:
    """(line, dotted name) of every module and imported name in ``path``
    (``from gcs.core import scurve`` gives ``gcs.core`` and ``gcs.core.scurve``)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out += [(node.lineno, node.module),
                    *((node.lineno, f"{node.module}.{a.name}") for a in node.names)]
    return out


SIM_SOURCES = [p for p in SOURCES if layer_of(module_of(p)) == "sim"]


@pytest.mark.parametrize("path", SIM_SOURCES, ids=lambda p: str(p.relative_to(GCS)))
def test_the_simulator_does_not_fly_by_the_planners_motion_model(path):
    rel = str(path.relative_to(GCS))
    bad = [f"{rel}:{line}: imports {name}" for line, name in _imported_names(path)
           if any(name == m or name.startswith(m + ".") for m in PLANNER_MOTION)]
    assert not bad, "\n".join(bad)


def test_the_motion_model_check_sees_a_name_import(tmp_path):
    fake = tmp_path / "x.py"
    fake.write_text("from gcs.core import scurve\nimport gcs.core.motion as m\n")
    names = {n for _, n in _imported_names(fake)}
    assert {"gcs.core.scurve", "gcs.core.motion"} <= names


def test_deconflict_has_no_import_circle():
    assert _circles(_import_graph("deconflict")) == []


def test_the_circle_check_sees_a_circle():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _loaded_by(*argv: str) -> set[str]:
    """Top-level modules a fresh ``python -m gcs.cli ARGV`` imports."""
    code = ("import sys, runpy; sys.argv = ['gcs', *sys.argv[1:]]\n"
            "try:\n    runpy.run_module('gcs.cli', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print('MODULES', ' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    return set(out.rsplit("MODULES", 1)[1].split())


def test_gcs_help_imports_no_workflow():
    loaded = _loaded_by("--help")
    assert not loaded & {"numpy", "scipy", "matplotlib", "mavsdk", "asyncio", "pymavlink"}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_command_s_help_loads_nothing_heavy(command):
    assert not _loaded_by(command, "--help") & set(HEAVY)
