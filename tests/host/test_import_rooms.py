"""The host package's rooms import only the rooms below them (README "Rooms and their imports").

Every `import capskin.X` / `from capskin.X import ...` in host/capskin, at module level or inside a
function, is an edge from the importing room to room X. An edge not in ALLOWED fails, naming the
file and line; ALLOWED itself must stay acyclic, and every room in the tree must be placed in it.
"""

from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "host" / "capskin"

# room -> the rooms it may import. "base" is the modules directly in capskin/ (paths, isolation);
# `__main__` belongs to cli. Lowest first.
ALLOWED: dict[str, set[str]] = {
    "base": set(),
    "protocol": {"base"},
    "model": {"base", "protocol"},
    "config": {"base", "protocol", "model"},
    "ros2": {"base", "config"},
    "record": {"base", "protocol", "config", "ros2"},
    "joints": {"base", "config", "record", "ros2"},
    "sim": {"base", "protocol", "config"},
    "link": {"base", "protocol", "config"},
    "linuxboard": {"base", "protocol", "config", "sim", "link"},
    "flash": {"base", "protocol", "config", "link"},
    "outputs": {"base", "protocol", "config", "record", "ros2"},
    "pipeline": {"base", "protocol", "model", "config", "record", "joints", "link", "outputs"},
    "score": {"base", "protocol", "model", "config", "record", "sim", "pipeline"},
    "plot": {"base", "record", "score"},
    "app": {
        "base",
        "protocol",
        "model",
        "config",
        "ros2",
        "record",
        "joints",
        "link",
        "linuxboard",
        "outputs",
        "pipeline",
    },
}
ALLOWED["cli"] = set(ALLOWED)  # the command: every room


def room_of(package: Path, path: Path) -> str:
    rel = path.relative_to(package)
    if len(rel.parts) > 1:
        return rel.parts[0]
    return "cli" if rel.stem == "__main__" else "base"


def _room_of_module(package: Path, module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "capskin":
        return None
    if len(parts) == 1:
        return "base"
    return parts[1] if (package / parts[1]).is_dir() else ("cli" if parts[1] == "__main__" else "base")


def imported_modules(tree: ast.AST, own: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import; `from capskin import x` counts as capskin.x."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the importing module's package
                base = own.split(".")[: -node.level]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module == "capskin":
                out += [(node.lineno, f"capskin.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, module))
    return out


def forbidden_edges(package: Path, allowed: dict[str, set[str]]) -> list[str]:
    """Every import between rooms that `allowed` does not permit, as 'file:line room -> room (module)'."""
    problems = []
    for path in sorted(package.rglob("*.py")):
        src = room_of(package, path)
        if src not in allowed:
            problem = f"room {src!r} is not placed in the room graph"
            problems += [] if problem in problems else [problem]
            continue
        rel = path.relative_to(package.parent).with_suffix("")
        own = ".".join(rel.parts if rel.name != "__init__" else rel.parts[:-1] + ("__init__",))
        for line, module in imported_modules(ast.parse(path.read_text(), str(path)), own):
            dst = _room_of_module(package, module)
            if dst is None or dst == src or dst in allowed[src]:
                continue
            problems.append(f"{path.relative_to(package)}:{line} {src} -> {dst} ({module})")
    return problems


def test_rooms_import_only_the_rooms_below_them():
    assert forbidden_edges(PACKAGE, ALLOWED) == []


def test_the_room_graph_is_acyclic_and_names_only_rooms():
    try:
        order = list(TopologicalSorter(ALLOWED).static_order())
    except CycleError as exc:  # pragma: no cover - the failure message is the point
        pytest.fail(f"the allowed room graph has a cycle: {exc.args[1]}")
    assert set(order) == set(ALLOWED)
    rooms = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms | {"base"} == set(ALLOWED)


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "capskin"
    for name, text in files.items():
        f = pkg / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    for d in [pkg, *[p for p in pkg.rglob("*") if p.is_dir()]]:
        (d / "__init__.py").touch()
    return pkg


@pytest.mark.parametrize(
    "text",
    [
        "from capskin.outputs.status import BoardStatus\n",  # link -> outputs (sideways)
        "def f():\n    import capskin.outputs.base\n",  # a lazy import counts too
        "from capskin import outputs\n",
        "from ..outputs import base\n",  # relative
    ],
)
def test_a_forbidden_edge_is_found_with_file_and_line(tmp_path, text):
    pkg = _tree(tmp_path, {"link/session.py": text, "outputs/base.py": "", "paths.py": ""})
    allowed = {"base": set(), "link": {"base"}, "outputs": {"base"}}
    problems = forbidden_edges(pkg, allowed)
    assert (
        len(problems) == 1 and problems[0].startswith("link/session.py:") and "link -> outputs" in problems[0]
    )


def test_an_unplaced_room_is_reported(tmp_path):
    pkg = _tree(tmp_path, {"newroom/x.py": "import capskin.paths\n", "paths.py": ""})
    assert forbidden_edges(pkg, {"base": set()}) == ["room 'newroom' is not placed in the room graph"]


def test_the_readme_states_the_same_room_graph():
    readme = (PACKAGE.parents[1] / "README.md").read_text()
    section = readme[readme.index("**Rooms and their imports**") :]
    stated: dict[str, set[str]] = {}
    lines = section.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("|---")) + 1
    for line in lines[first:]:
        if not line.startswith("| "):
            break
        room, may = (cell.strip() for cell in line.strip("|").split("|"))
        name = room.split()[0].strip("`")
        stated[name] = set() if may == "nothing" else {r.strip() for r in may.split(",")}
    every_room = set(ALLOWED) - {"cli"}
    stated["cli"] = every_room if stated.get("cli") == {"every room"} else stated.get("cli", set())
    assert stated == ALLOWED
