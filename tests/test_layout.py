"""The planner package's shape (issue 22): its modules in the order of the
data flow, each importing only the modules before it (no import runs back
up), none over about 400 lines and no function over about 80, and the old
import path ``jaxplan.planner.<name>`` of every public name still works."""

import ast
from pathlib import Path

import jaxplan.planner as planner

PKG = Path(planner.__file__).parent
# The order of the data flow; __init__ (plan, plan_batch) is on top of all.
ORDER = [
    "params",
    "sampling",  # the buffers and reductions XLA's CPU backend needs, used from the clearances on
    "ik",
    "clearance",
    "horizon",
    "floating",
    "capture",
    "costs",
    "noisbpp",
    "knowledge",
    "checks",
    "outcome",
    "__init__",
]
# What the package may import from the rest of jaxplan: the models below it.
BELOW = {"attitude", "dynamics", "guidance", "kinematics", "los", "potential", "profiles", "target", "_util"}


def _imports(tree):
    """(sibling modules, jaxplan modules) a module imports."""
    sib, top = set(), set()
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom) and n.level == 1:
            sib |= {n.module} if n.module else {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom) and n.level == 2:
            top |= {n.module.split(".")[0]} if n.module else {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom | ast.Import) and getattr(n, "level", 0) == 0:
            names = [n.module] if isinstance(n, ast.ImportFrom) else [a.name for a in n.names]
            assert not any(x and x.startswith("jaxplan") for x in names), "absolute jaxplan import"
    return sib, top


def test_every_module_is_in_the_order():
    assert sorted(p.stem for p in PKG.glob("*.py")) == sorted(ORDER)


def test_imports_run_downward_only():
    for i, name in enumerate(ORDER):
        tree = ast.parse((PKG / f"{name}.py").read_text())
        sib, top = _imports(tree)
        assert sib <= set(ORDER[:i]), f"{name} imports {sorted(sib - set(ORDER[:i]))}, not before it"
        assert top <= BELOW, f"{name} imports {sorted(top - BELOW)} from above the planner"


def test_modules_and_functions_are_short():
    for name in ORDER:
        text = (PKG / f"{name}.py").read_text()
        assert len(text.splitlines()) <= 400, name
        tree = ast.parse(text)
        assert ast.get_docstring(tree), f"{name} has no module docstring"
        for n in ast.walk(tree):
            if isinstance(n, ast.FunctionDef):
                assert n.end_lineno - n.lineno + 1 <= 80, f"{name}.{n.name}"


# Every public name of jaxplan/planner.py at 6dd7a49, before it became this
# package (read from ``git show 6dd7a49:jaxplan/planner.py``).
OLD_PUBLIC = """FAILURE_MODES SERIOUS MINOR Weights PlanParams PlanStatic Trace Outcome
orientation_error ik_dls step_draws config_cost velocity_cost LIMIT_PENALTY N_TF IK_NULL_GAIN
SING_GUARD SING_PENALTY N_BLOCKS LEAD_ANGLE STATION_STRIDE STATION_CONE_DEG STATION_CHUNK
select_station Timeline CaptureState timeline CAP_SLACK capture_rates capture_state refine_capture
noisbpp_step trajectory_segments joint_state Checks check_trajectory plan branch_limits
plan_with_guidance plan_trace plan_batch""".split()


def test_the_old_import_paths_still_work():
    for k in OLD_PUBLIC:
        assert k in planner.__all__ and hasattr(planner, k), k
    for k in planner.__all__:
        assert hasattr(planner, k), k
    assert callable(planner.timeline) and callable(planner.plan)
