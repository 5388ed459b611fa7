"""The package's shape: its layers import downwards only, no import cycle, no module over 400 lines and no function
over 60.

The layers (docs: layout of the package): ``benchmark`` is plain data (suites, catalogue, protocol, records) and
imports nothing else of ours; ``sim`` is the simulator, on top of it; ``policies`` never needs the simulator, so a
policy's own environment can serve it; ``results`` and ``report`` read records; ``run`` rolls policies out in the
simulator; ``simpler`` is SimplerEnv's env API over the suites, for loops written against SimplerEnv; ``revla``
(ReVLA's reversal and depth probe) works on checkpoints and rendered scenes; ``cli`` is the command on top of all.
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ood_bench"
FIDELITY = PACKAGE.parent / "fidelity"  # the investigation tools beside the package: held to the same function length
MAX_LINES = 400
MAX_FUNCTION_LINES = 60
# layer -> the other layers it may import (a layer may always import its own modules)
ALLOWED_IMPORTS = {
    "benchmark": set(),
    "sim": {"benchmark"},
    "policies": {"benchmark"},
    "results": {"benchmark", "policies"},
    "report": {"benchmark", "results", "policies", "revla"},  # revla: the depth probe's results on the page
    "run": {"benchmark", "sim", "policies"},
    "simpler": {"benchmark", "sim"},  # SimplerEnv's env API over the suites, beside run (it rolls out nothing)
    "revla": {"benchmark", "sim", "policies", "run"},  # ReVLA's reversal and depth probe: tools on top of the runs
    "cli": {"benchmark", "sim", "policies", "results", "report", "run", "simpler", "revla"},
    "": {"sim"},  # the package's __init__: it registers the env ids (ood_bench.sim.registration imports no simulator)
}


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_layers_import_downwards_only():
    paths = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    assert {layer_of(m) for m in paths} == set(ALLOWED_IMPORTS), "a new layer: state what it may import"
    violations = [f"{name} imports {target}" for name, path in sorted(paths.items())
                  for target in sorted(imports_of(path, set(paths)))
                  if layer_of(target) != layer_of(name) and layer_of(target) not in ALLOWED_IMPORTS[layer_of(name)]]
    assert not violations, "\n".join(violations)


def test_the_direction_test_catches_a_violation(tmp_path):
    module = tmp_path / "ood_bench" / "benchmark" / "bad.py"
    module.parent.mkdir(parents=True)
    module.write_text("from ..sim import env\n\n\ndef f():\n    from ..run import runner\n")
    known = {"ood_bench.benchmark.bad", "ood_bench.sim.env", "ood_bench.run.runner"}
    found = imports_of(module, known, tmp_path / "ood_bench")
    assert found == {"ood_bench.sim.env", "ood_bench.run.runner"}
    assert not {layer_of(t) for t in found} & ALLOWED_IMPORTS["benchmark"]


def test_no_function_over_60_lines():
    long = {}
    for path in [*PACKAGE.rglob("*.py"), *FIDELITY.rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}"] = n
    assert not long, long


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str], package_dir: Path = PACKAGE) -> set[str]:
    """ood_bench modules that ``path`` imports anywhere (module level or inside functions)."""
    name = module_name(path, package_dir)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # `from pkg import mod` imports the module; `from pkg import name` the package (its __init__)
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in modules and t != name}
    return found


def test_no_import_cycle():
    paths = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {name: imports_of(path, set(paths)) for name, path in paths.items()}
    cycles, state = [], {}

    def visit(node, stack):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_no_module_over_400_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long
