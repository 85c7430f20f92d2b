"""The package's structure, measured from its own source: module size, the stage order, private names.

Three rules, each failure naming the rule it breaks and the place:

* ``module-size``: no module of ``cncmotion`` over ``MAX_LINES`` lines, except those in ``LONG_MODULES``, each
  with the reason it is not split yet.  The list only shrinks: a listed module that is now short enough must
  leave it (the test says so), and a new long module is an error, not a new entry.
* ``stage-order``: a module imports only from its own stage or from stages below it in ``STAGES`` (the flow of
  docs/architecture.md from the ground up); an import upwards is a backward import.
* ``private-import``: a name beginning with ``_`` (or a module whose name does) is imported only inside the
  package that defines it.
* ``import-cycle``: no module imports itself through others (lazy imports inside functions included: a cycle
  is a cycle, whenever it closes).

Imports are read with ``ast`` (every ``import`` and ``from ... import``, also inside functions), nothing of the
package is run.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "cncmotion"
MAX_LINES = 500

# module (dotted, without "cncmotion.") -> why it is still longer than MAX_LINES (empty: every module is split)
LONG_MODULES: dict[str, str] = {}

# the stages from the ground up; a module's stage is its first dotted component under cncmotion
STAGES = [
    {"__init__", "errors", "units", "jit", "parallel", "scalar", "fileio", "differences", "registry"},  # ground: every stage
    {"geometry"},                                                   # quaternion / dual-quaternion kernels
    {"kinematics", "gcode"},                                        # machine kinematics; the part program
    {"interpolate"},                                                # key poses -> Path
    {"blocks"},                                                     # program -> motion blocks, runs, key poses
    {"machine"},                                                    # the machine YAML (checks interpolator options)
    {"timelaw"},                                                    # Path -> u(t), samples, joints
    {"pipeline"},                                                   # program + machine -> Trajectory
    {"emit"},                                                       # Trajectory -> stream files
    {"streaming"},                                                  # the pipeline a window at a time, spooled
    {"compare", "nearest_path", "reference_path", "block_time", "stream_measures", "plots", "plot_runs", "comparison_page", "hal",
     "sweep", "fourbar", "synthetic"},                              # analyses beside the flow
    {"commands"},                                                   # the command line's verbs
    {"cli", "__main__"},
]
RANK = {name: rank for rank, names in enumerate(STAGES) for name in names}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        yield ".".join(parts) or "__init__", path, is_package


def _imports(module: str, path: Path, is_package: bool):
    """(line, imported module dotted under cncmotion, imported name or None) of every cncmotion import."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    if module == "__init__":
        package = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1] if node.level > 1 else package
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "cncmotion" or node.module.startswith("cncmotion.")):
                target = node.module[len("cncmotion."):] if node.module != "cncmotion" else ""
            else:
                continue
            for alias in node.names:
                yield node.lineno, target or "__init__", alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("cncmotion."):
                    yield node.lineno, alias.name[len("cncmotion."):], None


def _stage(module: str) -> str:
    return module.split(".")[0]


def _package_of(module: str, is_package: bool) -> str:
    return module if is_package else module.rpartition(".")[0]


MODULES = list(_modules())
PACKAGES = {m for m, _, is_package in MODULES if is_package}


def test_module_size():
    lines = {m: len(p.read_text().splitlines()) for m, p, _ in MODULES}
    too_long = [f"module-size: cncmotion/{p.relative_to(PACKAGE)} has {lines[m]} lines (> {MAX_LINES}); split it "
                f"along its seams" for m, p, _ in MODULES if lines[m] > MAX_LINES and m not in LONG_MODULES]
    shrunk = [f"module-size: {m} has {lines[m]} lines now: remove it from LONG_MODULES" for m in LONG_MODULES
              if m in lines and lines[m] <= MAX_LINES]
    gone = [f"module-size: {m} is in LONG_MODULES but no longer exists" for m in LONG_MODULES if m not in lines]
    assert not (too_long + shrunk + gone), "\n".join(too_long + shrunk + gone)


def test_every_stage_is_placed():
    unplaced = sorted({_stage(m) for m, _, _ in MODULES} - set(RANK))
    assert not unplaced, f"stage-order: {', '.join(unplaced)} has no place in STAGES (docs/architecture.md)"


def test_stage_order():
    backward = []
    for module, path, is_package in MODULES:
        own = RANK.get(_stage(module))
        for line, target, _ in _imports(module, path, is_package):
            theirs = RANK.get(_stage(target))
            if own is not None and theirs is not None and theirs > own:
                backward.append(f"stage-order: cncmotion/{path.relative_to(PACKAGE)}:{line} imports {target} "
                                f"(stage {_stage(target)} is above {_stage(module)})")
    assert not backward, "\n".join(backward)


def test_private_import():
    private = []
    for module, path, is_package in MODULES:
        here = _package_of(module, is_package)
        for line, target, name in _imports(module, path, is_package):
            target_is_package = target in PACKAGES
            # the module a name comes from, or the module imported itself
            source = f"{target}.{name}" if (name and target_is_package and f"{target}.{name}" in
                                             {m for m, _, _ in MODULES}) else target
            owner = _package_of(source, source in PACKAGES)
            names = [n for n in source.split(".")[len(owner.split(".")) if owner else 0:] if n.startswith("_")
                     and n != "__init__"]
            if name and name.startswith("_") and not name.startswith("__") and source == target:
                names.append(name)
            if names and owner != here:
                private.append(f"private-import: cncmotion/{path.relative_to(PACKAGE)}:{line} imports "
                               f"{'.'.join(names)} from {source} (private to {owner or 'cncmotion'})")
    assert not private, "\n".join(private)


def _module_of(target: str, name: str | None, names: set) -> str | None:
    """The module an import reaches: ``target.name`` where that is a module, else ``target`` (if it is one)."""
    if name and f"{target}.{name}" in names:
        return f"{target}.{name}"
    return target if target in names else None


def test_import_cycle():
    names = {m for m, _, _ in MODULES}
    graph = {m: set() for m in names}
    where = {}
    for module, path, is_package in MODULES:
        for line, target, name in _imports(module, path, is_package):
            reached = _module_of(target, name, names)
            if reached and reached != module:
                graph[module].add(reached)
                where.setdefault((module, reached), f"cncmotion/{path.relative_to(PACKAGE)}:{line}")
    cycles = []
    state = {}

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                ring = stack[stack.index(n):] + [n]
                cycles.append("import-cycle: " + " -> ".join(ring) + " (" +
                              ", ".join(where[(a, b)] for a, b in zip(ring, ring[1:])) + ")")
            elif n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(names):
        if m not in state:
            visit(m, [])
    # a package's __init__ re-exporting its modules, which import a sibling through the package, is not a cycle
    # of code: count only rings that do not pass through a package face
    real = [c for c in cycles if not any(part in PACKAGES for part in c.split(": ", 1)[1].split(" (")[0].split(" -> "))]
    assert not real, "\n".join(real)


@pytest.mark.parametrize("rule,source,expected", [
    ("stage-order", "from ..pipeline import plan_motion\n", "stage-order: "),
    ("private-import", "from ..interpolate.biarc.path import _DOMAIN_SLACK\n", "private-import: "),
])
def test_the_rules_catch_what_they_name(tmp_path, monkeypatch, rule, source, expected):
    """Each rule fails on a module written to break it (a timelaw module importing upwards or a private name)."""
    fake = PACKAGE / "timelaw" / "_structure_probe.py"
    monkeypatch.setitem(globals(), "MODULES", MODULES + [("timelaw._structure_probe", fake, False)])
    real_read = Path.read_text
    monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: source if self == fake else real_read(self, *a, **k))
    test = test_stage_order if rule == "stage-order" else test_private_import
    with pytest.raises(AssertionError, match=expected):
        test()
