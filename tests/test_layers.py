"""The package layout (README "Layout"): a module imports only from its own layer or below, and the
module-level imports have no circle. Read from the source with ``ast``; nothing is imported."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "flexspace"

# Layers from the bottom up; a module's layer is its subpackage (or its own name at the top level).
LAYERS = ["version", "errors", "model", "dynamics", "robot", "simulation", "analysis", "io", "app"]
RANK = {name: k for k, name in enumerate(LAYERS)}
RANK["__init__"] = len(LAYERS)  # the public API re-exports every layer


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__"
    return parts[1]


def imports(path: Path):
    """(imported flexspace module, line, module level?) for every import in the file, also inside functions."""
    tree = ast.parse(path.read_text(), str(path))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for n in names:
            if n == "flexspace" or n.startswith("flexspace."):
                yield n, node.lineno, id(node) in top


def sources():
    return sorted(p for p in SRC.rglob("*.py"))


def existing_module(name: str):
    """The longest prefix of ``name`` that is a module file of the package (``a.b.f`` -> ``a.b``)."""
    parts = name.split(".")
    while parts:
        p = SRC.parent.joinpath(*parts)
        if p.with_suffix(".py").exists() or (p / "__init__.py").exists():
            return ".".join(parts)
        parts.pop()
    return None


def test_every_module_has_a_layer():
    for p in sources():
        assert layer_of(module_name(p)) in RANK, f"{p.relative_to(SRC)} is in no layer of {LAYERS}"


def test_no_import_from_a_higher_layer():
    bad = []
    for p in sources():
        me = module_name(p)
        for target, line, _ in imports(p):
            mod = existing_module(target)
            if mod is None or mod == "flexspace":
                if me != "flexspace" and target.rpartition(".")[2] not in ("__version__",) and mod == "flexspace":
                    bad.append(f"{p.relative_to(SRC)}:{line} imports {target} from the top-level package")
                continue
            if RANK[layer_of(mod)] > RANK[layer_of(me)]:
                bad.append(f"{p.relative_to(SRC)}:{line} ({layer_of(me)}) imports {mod} ({layer_of(mod)})")
    assert not bad, "imports that run up the layers:\n" + "\n".join(bad)


def test_module_level_imports_have_no_circle():
    graph = {}
    for p in sources():
        me = module_name(p)
        graph[me] = {m for t, _, top in imports(p) if top and (m := existing_module(t)) and m != me
                     and not me.startswith(m + ".") and m != "flexspace"}
    seen, stack = set(), []

    def visit(n):
        if n in stack:
            raise AssertionError("import circle: " + " -> ".join(stack[stack.index(n):] + [n]))
        if n in seen:
            return
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            visit(m)
        stack.pop()
        seen.add(n)

    for n in sorted(graph):
        visit(n)


def test_the_checker_sees_an_upward_import(tmp_path, monkeypatch):
    """The rule above can fail: a dynamics module importing the simulation layer is caught."""
    fake = tmp_path / "flexspace"
    (fake / "dynamics").mkdir(parents=True)
    (fake / "simulation").mkdir()
    for d in (fake, fake / "dynamics", fake / "simulation"):
        (d / "__init__.py").write_text("")
    (fake / "simulation" / "integrate.py").write_text("X = 1\n")
    (fake / "dynamics" / "system.py").write_text("def f():\n    from flexspace.simulation.integrate import X\n")
    monkeypatch.setitem(globals(), "SRC", fake)
    with pytest.raises(AssertionError, match="imports flexspace.simulation.integrate"):
        test_no_import_from_a_higher_layer()


def test_benchmarks_have_no_import_circle():
    bench = SRC.parents[1] / "benchmarks"
    local = {p.stem for p in bench.glob("*.py")}
    graph = {}
    for p in bench.glob("*.py"):
        tree = ast.parse(p.read_text())
        graph[p.stem] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in local:
                graph[p.stem].add(node.module)
            elif isinstance(node, ast.Import):
                graph[p.stem] |= {a.name for a in node.names if a.name in local}
    for a, deps in graph.items():
        for b in deps:
            assert a not in graph.get(b, ()), f"benchmarks/{a}.py and benchmarks/{b}.py import each other"


MAX_KERNEL_PARAMETERS = 10


def njit_functions(path: Path):
    """(name, line, parameter count) of every function in the file decorated by ``njit``
    (``@njit``, ``@njit(...)``, ``@numba.njit(...)``)."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef):
            continue
        for d in node.decorator_list:
            f = d.func if isinstance(d, ast.Call) else d
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name == "njit":
                a = node.args
                n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
                yield node.name, node.lineno, n
                break


def test_every_kernel_signature_is_short():
    """Issue 21: a compiled kernel takes at most MAX_KERNEL_PARAMETERS parameters; state, inputs,
    options and outputs travel in named records (namedtuples, as ModelArrays and Workspace)."""
    kernels = [(p, *k) for p in sources() for k in njit_functions(p)]
    assert len(kernels) > 50, "the checker finds the kernels"
    long = [f"{p.relative_to(SRC)}:{line} {name} has {n} parameters" for p, name, line, n in kernels
            if n > MAX_KERNEL_PARAMETERS]
    assert not long, f"kernels with more than {MAX_KERNEL_PARAMETERS} parameters:\n" + "\n".join(long)


def test_the_kernel_checker_counts_parameters(tmp_path):
    f = tmp_path / "k.py"
    f.write_text("from numba import njit\nimport numba\n\n@njit(cache=True)\ndef a(x, y, *z, w=1):\n    pass\n\n"
                 "@numba.njit\ndef b(x):\n    pass\n\ndef c(x, y):\n    pass\n")
    assert list(njit_functions(f)) == [("a", 5, 4), ("b", 9, 1)]
