"""The package's shape (issues 12 and 16): one pinocchio and one PyBullet module, the body's geometry read in
the model only, no module reaching into another's private names, modules small and packages of a few modules,
imports down the layers and down the motion stages, the contact model's numbers in one module."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "gaitlab"
#: Longest module allowed in gaitlab/experiments/ (one concept each), lines.
EXPERIMENT_MODULE_MAX_LINES = 300
#: Longest module allowed anywhere else, lines (issue 16: none over 400).
MODULE_MAX_LINES = 400
#: Modules allowed to be longer, each one concept that needs the room (issue 16: none).
LONG_MODULES: dict[str, str] = {}
#: Most modules a package holds (``__init__`` not counted).
PACKAGE_MAX_MODULES = 12
#: The layers, bottom first: a module imports only from its own layer or those below
#: (``gaitlab/__init__.py``'s data flow). Top-level modules by name, packages by folder.
LAYERS = (("constants", "errors", "jsonable", "rotations", "runlength"), ("model",), ("motion",), ("sim",),
          ("analysis",), ("output",), ("validation", "experiments"), ("tools", "study"), ("cli", "cli_options"))
#: The stages of ``gaitlab.motion``, bottom first: files in (``trials``; ``plates`` read with the trials' file
#: syntax), plans (``retarget`` for replays, ``pattern`` for walks: siblings that do not import each other), and
#: the torques a plan needs.
MOTION_STAGES = (("trials",), ("plates",), ("retarget", "pattern"), ("feedforward",))
#: The contact model's default numbers (sphere stiffness and damping, toe spring and damper): written in
#: ``gaitlab/model/contact.py`` only.
CONTACT_NUMBERS = ("2.0e5", "2e5", "1.0e3", "0.6 * 180", "0.025 * 180")
#: The body's geometry (sphere and link offsets): attributes only the model reads.
GEOMETRY_ATTRIBUTES = {"spheres", "x_m", "medial_m", "sphere_center_z_m"}


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _private_imports(path: Path) -> list[str]:
    """``from gaitlab.x import _name`` and ``gaitlab.x._name`` attribute uses in ``path``."""
    found = []
    tree = ast.parse(path.read_text(), filename=str(path))
    gaitlab_aliases = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("gaitlab"):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {node.module}.{alias.name}")
                elif node.module == "gaitlab" or node.module.startswith("gaitlab."):
                    gaitlab_aliases.add(alias.asname or alias.name)
    for node in ast.walk(tree):  # module.attribute on an imported gaitlab module
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in gaitlab_aliases
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {node.value.id}.{node.attr}")
    return found


def test_no_module_imports_a_private_name_of_another():
    found = [hit for path in _modules() for hit in _private_imports(path)]
    assert not found, "private names used across modules:\n" + "\n".join(found)


def test_the_experiment_modules_are_small():
    folder = PACKAGE / "experiments"
    assert (folder / "__init__.py").is_file() and not (PACKAGE / "experiments.py").exists()
    sizes = {p.name: len(p.read_text().splitlines()) for p in folder.glob("*.py")}
    too_long = {name: n for name, n in sizes.items() if n > EXPERIMENT_MODULE_MAX_LINES}
    assert not too_long, f"over {EXPERIMENT_MODULE_MAX_LINES} lines: {too_long}"


def test_every_module_says_what_it_is():
    missing = [str(p.relative_to(PACKAGE.parent)) for p in (PACKAGE / "experiments").glob("*.py")
               if ast.get_docstring(ast.parse(p.read_text())) is None]
    missing += [str(p.relative_to(PACKAGE.parent)) for p in (PACKAGE / "tools").glob("*.py")
                if ast.get_docstring(ast.parse(p.read_text())) is None]
    assert not missing, f"modules without a docstring: {missing}"


def _imported_top_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _rel(path: Path) -> str:
    return str(path.relative_to(PACKAGE.parent))


def test_one_module_imports_pinocchio_and_one_pybullet():
    pinocchio = [_rel(p) for p in _modules() if "pinocchio" in _imported_top_modules(p)]
    pybullet = [_rel(p) for p in _modules() if "pybullet" in _imported_top_modules(p)]
    assert pinocchio == ["gaitlab/model/dynamics.py"]
    assert pybullet == ["gaitlab/sim/engine.py"]  # pybullet_data (the embedded clip's package) is a different module


def test_only_the_model_reads_the_bodys_geometry():
    found = []
    for path in _modules():
        if path.parent.name == "model":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in GEOMETRY_ATTRIBUTES:
                found.append(f"{_rel(path)}:{node.lineno}: .{node.attr}")
    assert not found, "geometry re-derived outside gaitlab/model:\n" + "\n".join(found)


def test_modules_are_small_or_named():
    sizes = {_rel(p): len(p.read_text().splitlines()) for p in _modules()}
    too_long = {m: n for m, n in sizes.items() if n > MODULE_MAX_LINES and m not in LONG_MODULES}
    assert not too_long, f"over {MODULE_MAX_LINES} lines without a reason in LONG_MODULES: {too_long}"
    assert all(m in sizes for m in LONG_MODULES), "LONG_MODULES names a module that no longer exists"


def test_packages_hold_a_few_modules_each():
    packages = [PACKAGE, *(p.parent for p in PACKAGE.rglob("__init__.py") if p.parent != PACKAGE)]
    sizes = {_rel(d): len([m for m in d.glob("*.py") if m.name != "__init__.py"]) for d in packages}
    too_big = {d: n for d, n in sizes.items() if n > PACKAGE_MAX_MODULES}
    assert not too_big, f"packages over {PACKAGE_MAX_MODULES} modules (make a room of its own): {too_big}"


def _stage(module: str) -> int | None:
    parts = module.split(".")
    if parts[:2] != ["gaitlab", "motion"] or len(parts) < 3:
        return None
    return next((i for i, names in enumerate(MOTION_STAGES) if parts[2] in names), None)


def test_motion_stages_import_downwards_and_siblings_apart():
    found = []
    for path in (PACKAGE / "motion").rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        me = _stage(module)
        if me is None:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("gaitlab.motion."):
                other = _stage(node.module)
                own = module.split(".")[2] == node.module.split(".")[2]
                if other is not None and not own and other >= me:
                    found.append(f"{_rel(path)}:{node.lineno}: imports {node.module}")
    assert not found, "motion stages importing sideways or upwards:\n" + "\n".join(found)


def test_the_contact_models_numbers_are_written_once():
    found = []
    for path in _modules():
        if _rel(path) == "gaitlab/model/contact.py":
            continue
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            named = "stiff" in code or "damp" in code
            if any(number in code for number in CONTACT_NUMBERS) and "=" in code and named:
                found.append(f"{_rel(path)}:{lineno}: {line.strip()}")
    assert not found, "contact-model defaults outside gaitlab/model/contact.py:\n" + "\n".join(found)


def _layer(module: str) -> int:
    part = module.split(".")[1]
    return next(i for i, names in enumerate(LAYERS) if part in names)


def test_imports_go_down_the_layers():
    upward = []
    for path in _modules():
        if path.name == "__init__.py" and path.parent == PACKAGE:
            continue
        me = _layer(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("gaitlab."):
                if _layer(node.module) > me:
                    upward.append(f"{_rel(path)}:{node.lineno}: imports {node.module}")
    assert not upward, "imports against the data flow:\n" + "\n".join(upward)


def test_the_design_notes_map_every_module():
    """docs/design.md's package map names every module and package (regenerated from the docstrings)."""
    design = (PACKAGE.parent / "docs" / "design.md").read_text()
    table = design[design.index("## Package map"):]
    table = table[:table.index("\n## ", 5)]
    missing = []
    for path in _modules():
        if path.name == "__init__.py" and path.parent == PACKAGE:
            continue
        rel = path.relative_to(PACKAGE).as_posix().replace("/__init__.py", "/")
        if f"| `{rel}` |" not in table:
            missing.append(rel)
    assert not missing, f"docs/design.md's package map lacks: {missing}"


#: What the command line's import and a run's pre-loop modules must not load (issue 20: imports where they are
#: used): the figures' and the recording's libraries load after the loop; ``--help`` and argument errors load none
#: of the heavy ones.
AFTER_THE_LOOP = ("matplotlib", "rerun")
NOT_FOR_THE_COMMAND_LINE = AFTER_THE_LOOP + ("pandas", "pyarrow", "scipy.signal", "pybullet", "pinocchio")
#: A run's modules up to its first step: the runner, the simulator and each kind's planning (the replay's loader,
#: retarget and feed-forward; the walk's pattern).
PRE_LOOP_MODULES = ("gaitlab.experiments.registry", "gaitlab.experiments.runner", "gaitlab.experiments.lifecycle",
                    "gaitlab.sim.simulator", "gaitlab.experiments.replay", "gaitlab.experiments.replay_setup",
                    "gaitlab.experiments.walk", "gaitlab.experiments.standing", "gaitlab.motion.trials.loaders",
                    "gaitlab.motion.retarget.pipeline", "gaitlab.motion.feedforward")


def _loaded_after(*modules: str, then: str = "") -> set[str]:
    """The module names in ``sys.modules`` of a fresh interpreter after importing ``modules`` and running ``then``."""
    import json
    import subprocess
    import sys
    code = f"import importlib, json, sys\nfor m in {list(modules)!r}: importlib.import_module(m)\n{then}\n" \
           "print(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    return set(json.loads(done.stdout.splitlines()[-1]))


def test_the_command_line_and_a_runs_pre_loop_modules_leave_the_heavy_imports_for_later():
    cli = _loaded_after("gaitlab.cli")
    assert not cli & set(NOT_FOR_THE_COMMAND_LINE), sorted(cli & set(NOT_FOR_THE_COMMAND_LINE))
    runner = _loaded_after("gaitlab.cli", "gaitlab.experiments.runner")  # the table's pandas: in the write stage
    assert not runner & {"pandas", "pyarrow", *AFTER_THE_LOOP}, sorted(runner & {"pandas", "pyarrow", *AFTER_THE_LOOP})
    pre_loop = _loaded_after("gaitlab.cli", *PRE_LOOP_MODULES)
    assert not pre_loop & set(AFTER_THE_LOOP), sorted(pre_loop & set(AFTER_THE_LOOP))


#: What importing a run's pre-loop modules must not load (issue 20): pandas (the tables' library: the tabular
#: loaders and the table writer import it when they run) and scipy.signal with the scipy.stats it imports (each
#: filter imports it where it is designed or applied).
NOT_ON_A_RUNS_IMPORT = ("pandas", "pyarrow", "scipy.signal", "scipy.stats")


def test_a_runs_pre_loop_modules_import_neither_pandas_nor_scipy_stats():
    loaded = _loaded_after("gaitlab.cli", *PRE_LOOP_MODULES)
    assert not loaded & set(NOT_ON_A_RUNS_IMPORT), sorted(loaded & set(NOT_ON_A_RUNS_IMPORT))


def test_the_default_replays_clip_loads_without_pandas_or_a_filter():
    """The default replay's clip is DeepMimic JSON: reading and checking it needs no table library, and an
    unfiltered clip no scipy.signal (issue 20: neither is loaded before the default run's first step for it)."""
    then = "from gaitlab.motion.trials.loaders import default_trial\nassert default_trial().cyclic"
    loaded = _loaded_after("gaitlab.motion.trials.loaders", then=then)
    assert not loaded & set(NOT_ON_A_RUNS_IMPORT), sorted(loaded & set(NOT_ON_A_RUNS_IMPORT))
