"""The package's shape: subpackage layers, no import cycles, no private imports across modules,
a short step, and docstrings that cite papers rather than trackers or files outside the repo.

Parsed with ``ast`` (nothing is imported), so these run in well under a second."""
import ast
import os
import re

import pytest

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "jaxmps")

#: subpackages from the bottom up: a module may import from its own layer and those below it
LAYERS = ("data", "core", "numerics", "models", "solid", "motion", "solver", "analysis", "cases",
          "run", "calibration", "validation", "")  # "": the top-level modules (the API, cli, plots)


def _modules() -> dict[str, str]:
    out = {}
    for folder, _, files in os.walk(ROOT):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), os.path.dirname(ROOT))[:-3]
                name = rel.replace(os.sep, ".").removesuffix(".__init__")
                out[name] = os.path.join(folder, f)
    return out


MODULES = _modules()
TREES = {name: ast.parse(open(path).read(), path) for name, path in MODULES.items()}


def _type_checking_lines(tree) -> set[int]:
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in ast.walk(node):
                if hasattr(sub, "lineno"):
                    lines.add(sub.lineno)
    return lines


def _imports(name: str):
    """(imported jaxmps module, imported names, line) of every runtime import of ``name``."""
    tree, pkg = TREES[name], name if MODULES[name].endswith("__init__.py") else name.rpartition(".")[0]
    skip = _type_checking_lines(tree)
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("jaxmps"):
                    yield a.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            if not base.startswith("jaxmps"):
                continue
            names = [a.name for a in node.names]
            subs = [f"{base}.{n}" for n in names if f"{base}.{n}" in MODULES]
            if subs:
                for s in subs:
                    yield s, [], node.lineno
                rest = [n for n in names if f"{base}.{n}" not in MODULES]
                if rest:
                    yield base, rest, node.lineno
            else:
                yield base, names, node.lineno


def _layer(name: str) -> int:
    parts = name.split(".")
    sub = parts[1] if len(parts) > 2 or (len(parts) == 2 and f"jaxmps.{parts[1]}" in MODULES
                                            and MODULES[f"jaxmps.{parts[1]}"].endswith("__init__.py")) else ""
    return LAYERS.index(sub)


def test_every_module_sits_in_a_known_layer():
    for name in MODULES:
        assert name == "jaxmps" or _layer(name) >= 0, name


def test_modules_import_only_their_own_layer_and_those_below():
    bad = []
    for name in MODULES:
        if name == "jaxmps":
            continue
        for target, _, line in _imports(name):
            if target == "jaxmps" and name.count(".") == 1:
                continue  # a top-level module (cli) reading the public API
            if target == "jaxmps" or _layer(target) > _layer(name):
                bad.append(f"{name}:{line} imports {target}")
    assert not bad, "\n".join(bad)


def test_the_module_import_graph_has_no_cycle():
    graph = {n: {t for t, _, _ in _imports(n) if t in MODULES and t != n} for n in MODULES}
    # a package's __init__ re-exporting its own modules is the package, not a cycle
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in graph[n]:
            if m == "jaxmps" or (n.startswith(m + ".") and MODULES[m].endswith("__init__.py")):
                continue
            if state.get(m) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(m):] + [m]))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in MODULES:
        if n not in state:
            visit(n)


def test_no_module_imports_another_modules_private_names():
    bad = [f"{n}:{line} imports {t}.{x}" for n in MODULES for t, names, line in _imports(n)
           for x in names if x.startswith("_") and t != n]
    assert not bad, "\n".join(bad)


def _functions(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def test_the_step_is_a_short_list_of_phases():
    step = next(f for f in _functions(TREES["jaxmps.solver.forward"]) if f.name == "step")
    body_lines = step.end_lineno - step.body[1].lineno + 1  # after the docstring
    assert body_lines <= 40, body_lines
    calls = [n.func.attr for n in ast.walk(step) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Attribute) and isinstance(n.func.value, ast.Name)
             and n.func.value.id == "ph"]
    assert calls[:3] == ["start", "neighbours_k", "structure_members"] and calls[-1] == "finish"
    assert {"pressure", "correct", "diagnostics"} <= set(calls)


#: a function longer than this says why in its docstring (the word "long")
MAX_FUNCTION_LINES = 80


def test_long_functions_say_why():
    bad = []
    for name, tree in TREES.items():
        for f in _functions(tree):
            n = f.end_lineno - f.lineno + 1
            doc = ast.get_docstring(f) or ""
            if n > MAX_FUNCTION_LINES and "long" not in doc.lower():
                bad.append(f"{name}.{f.name}: {n} lines")
    assert not bad, "\n".join(bad)


#: what a docstring or comment in the package must not cite: trackers, sessions, files that a
#: user's clone does not have
FORBIDDEN = [r"\bissue\b", r"\bsessions?\b", r"\.\./shared", r"(?<!docs/)\bmethod\.md",
             r"\bcases\.md", r"\bstudy\.md", r"interfaces\.md", r"literature\.md",
             r"benchmarks/README", r"\[G\]", r"as I recall"]


@pytest.mark.parametrize("pattern", FORBIDDEN)
def test_docstrings_and_comments_cite_no_tracker_or_outside_file(pattern):
    hits = []
    for path in MODULES.values():
        for i, line in enumerate(open(path), 1):
            if re.search(pattern, line, re.IGNORECASE):
                hits.append(f"{path}:{i}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_docs_the_package_cites_exist_in_the_repository():
    repo = os.path.dirname(ROOT)
    cited = set()
    for path in MODULES.values():
        cited |= set(re.findall(r"docs/[\w/.-]+\.md", open(path).read()))
    missing = [c for c in sorted(cited) if not os.path.exists(os.path.join(repo, c))]
    assert cited and not missing, missing
