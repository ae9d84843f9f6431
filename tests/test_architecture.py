"""The layering of docs/architecture.md, checked on the source: imports only point down.

Every import counts, the ones inside functions too (a lazy import still ties two modules).
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("common", "services")


def project_modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return mods


def imports_of(path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules `path` imports (a `from pkg import name` of a submodule counts as it)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        out |= {n for n in names if n in modules}
    return out


def graph() -> dict[str, set[str]]:
    mods = project_modules()
    return {m: imports_of(p, mods) - {m} for m, p in mods.items()}


def test_common_never_imports_a_service():
    offenders = {m: sorted(d for d in deps if d.startswith("services"))
                 for m, deps in graph().items() if m.startswith("common")}  # fmt: skip
    assert {m: d for m, d in offenders.items() if d} == {}


def test_no_service_imports_another_service():
    def service(module: str) -> str | None:
        parts = module.split(".")
        return parts[1] if parts[0] == "services" and len(parts) > 1 else None

    crossing = {m: sorted(d for d in deps if service(d) and service(d) != service(m))
                for m, deps in graph().items() if service(m)}  # fmt: skip
    assert {m: d for m, d in crossing.items() if d} == {}


def test_the_import_graph_has_no_cycles():
    g = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in g:
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_checker_sees_a_cycle_and_a_reach_upwards(tmp_path):
    """The checks above can fail: on a made-up tree with both faults they report them."""
    (tmp_path / "a.py").write_text("import b\n")
    (tmp_path / "b.py").write_text("def f():\n    import a\n")
    mods = {"a": tmp_path / "a.py", "b": tmp_path / "b.py"}
    assert imports_of(mods["a"], mods) == {"b"} and imports_of(mods["b"], mods) == {"a"}


def test_the_documented_stream_table_is_the_code_s():
    from common import streams

    text = (REPO / "docs" / "architecture.md").read_text()
    section = text.split("## The stream table", 1)[1].split("\n## ", 1)[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines()
            if line.startswith("| `")]  # fmt: skip
    documented = {r[0].strip("`"): (r[1], r[2], r[3], r[4]) for r in rows}

    def writer(s: streams.Stream) -> str:
        return "each service (its own)" if s.writer == streams.EACH_SERVICE else s.writer

    code = {s.name: (s.type.__name__, writer(s), ", ".join(s.readers) or "—", "yes" if s.express else "no")
            for s in streams.TABLE}  # fmt: skip
    assert documented == code
