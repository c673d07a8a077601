"""The package's layout rules (README "Layout"): layers, no import cycles, module size, fast start."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

import origami_haptics

PKG = Path(origami_haptics.__file__).parent
ROOT = PKG.parent.parent


def test_import_contracts_are_kept():
    # the contracts live in pyproject.toml; lint-imports is import-linter's command
    exe = shutil.which("lint-imports")
    assert exe, "import-linter is a test dependency"
    r = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml"), "--no-cache"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in sorted(adj):
        if root in index:
            continue
        work = [(root, iter(adj[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        x = stack.pop()
                        on.discard(x)
                        comp.append(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
            elif w not in index:
                index[w] = low[w] = counter
                counter += 1
                stack.append(w)
                on.add(w)
                work.append((w, iter(adj[w])))
            elif w in on:
                low[v] = min(low[v], index[w])
    return out


def test_import_graph_has_no_cycles():
    # every import counts, TYPE_CHECKING and function-level ones included: a cycle hidden in a function is a cycle
    graph = grimp.build_graph("origami_haptics", cache_dir=None)
    assert _cycles(graph) == []


def test_cycle_finder_finds_a_cycle():
    # the check above must be able to fail
    g = grimp.ImportGraph()
    for m in ("a", "b", "c"):
        g.add_module(m)
    g.add_import(importer="a", imported="b")
    g.add_import(importer="b", imported="c")
    g.add_import(importer="c", imported="a")
    assert _cycles(g) == [["a", "b", "c"]]


@pytest.mark.parametrize("path", sorted(p for p in PKG.rglob("*.py") if p.name != "_fk_coefficients.py"),
                         ids=lambda p: p.relative_to(PKG).as_posix())
def test_no_module_over_500_lines(path):
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= 500, f"{path.relative_to(PKG)} has {n} lines; split it by what it owns"


def test_no_backend_switching():
    # plotting modules use matplotlib's object API; a library must not switch the user's backend
    hits = [p.relative_to(PKG).as_posix() for p in PKG.rglob("*.py") if "matplotlib.use(" in p.read_text()]
    assert hits == []


def test_cli_imports_neither_numpy_nor_the_model():
    code = ("import sys, origami_haptics.cli.main as m; m.build_parser(); "
            "print(sorted(k for k in ('numpy', 'numba', 'origami_haptics.model', 'origami_haptics.mechanism') "
            "if k in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


def test_numba_cache_key_covers_every_subpackage(tmp_path):
    # a changed kernel in any subpackage must give a new cache folder, or stale compiled code would run
    copy = tmp_path / "pkg"
    shutil.copytree(PKG, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = origami_haptics._source_key(copy)
    assert before == origami_haptics._source_key(PKG)
    kernel = copy / "haptics" / "_kernels.py"
    kernel.write_text(kernel.read_text() + "\n# edited\n")
    assert origami_haptics._source_key(copy) != before
    (copy / "mechanism" / "new_module.py").write_text("x = 1\n")
    assert len({before, origami_haptics._source_key(copy)}) == 2


def test_public_api_is_unchanged():
    for name in origami_haptics.__all__:
        assert getattr(origami_haptics, name) is not None, name


@pytest.mark.parametrize("where, name", [
    ("origami_haptics.experiments.frequency", "BandwidthResult"), ("origami_haptics.experiments.demos", "DemoResult"),
    ("origami_haptics.mechanism.fk", "FKSolutions"), ("origami_haptics.mechanism.statics", "ForceCapability"),
    ("origami_haptics.paper.reproduce", "Reproduction"), ("origami_haptics.sim.closed_loop", "ClosedLoopResult"),
    ("origami_haptics.workspace.analysis", "WorkspaceResult"), ("origami_haptics.workspace.convergence", "Convergence"),
    ("origami_haptics.workspace.force_map", "ForceMap"), ("origami_haptics.device.runlog", "RunLog"),
    ("origami_haptics.design.results", "Results"),
])
def test_result_objects_have_to_dict(where, name):
    import importlib

    cls = getattr(importlib.import_module(where), name)
    assert callable(getattr(cls, "to_dict", None)), f"{name} has no to_dict()"


@pytest.mark.parametrize("where, name", [
    ("origami_haptics.experiments.frequency", "BandwidthResult"), ("origami_haptics.experiments.demos", "DemoResult"),
    ("origami_haptics.experiments.bandwidth", "SensitivityStudy"), ("origami_haptics.sim.closed_loop", "ClosedLoopResult"),
    ("origami_haptics.workspace.analysis", "WorkspaceResult"), ("origami_haptics.workspace.force_map", "ForceMap"),
    ("origami_haptics.device.runlog", "RunLog"), ("origami_haptics.design.results", "Results"),
])
def test_result_objects_with_figures_have_plot(where, name):
    """Every result whose figures the package draws is plotted through its own .plot() (the plotting modules are
    reached only that way; the CLI and the reports call it)."""
    import importlib

    cls = getattr(importlib.import_module(where), name)
    assert callable(getattr(cls, "plot", None)), f"{name} has no plot()"


#: Imports of another subpackage's private module or name, each with its reason; nothing else may do it.
_PRIVATE_CROSSINGS = {
    ("origami_haptics.control._scene_kernels", "origami_haptics.haptics._body_kernels"):
        "the rendering tick steps the world inside its one compiled call (World.kernel_arrays hands it the arrays)",
    ("origami_haptics.sim.plant", "origami_haptics.mechanism._chain_kernels"): "compiled plant: compiled kinematics",
    ("origami_haptics.sim.plant", "origami_haptics.mechanism._fourbar_kernels"): "compiled plant: the four-bar",
    ("origami_haptics.sim.plant", "origami_haptics.mechanism._jacobian_kernels"): "compiled plant: dp/dq",
    ("origami_haptics.sim.closed_loop", "origami_haptics.control.pid._A"): "compiled loop reads the packed PID",
    ("origami_haptics.sim.closed_loop", "origami_haptics.control.pid._ILIM"): "compiled loop reads the packed PID",
    ("origami_haptics.sim.closed_loop", "origami_haptics.control.pid._TORQUE_TO_CURRENT"): "packed PID",
    ("origami_haptics.workspace.poses", "origami_haptics.mechanism._ik_kernels"): "batched kernels over 1e6 poses",
    ("origami_haptics.workspace.poses", "origami_haptics.mechanism._jacobian_kernels"): "batched kernels, 1e6 poses",
    ("origami_haptics.workspace.poses", "origami_haptics.mechanism._singularity_kernels"): "batched conditioning",
    # capability_into has no batched checked equivalent
    ("origami_haptics.workspace.poses", "origami_haptics.mechanism._statics_kernels"): "batched force capability",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._chain_kernels"): "batched evaluation of designs",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._ik_kernels"): "batched evaluation of designs",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._batch_ik"): "one call for many designs",
    ("origami_haptics.workspace.fused", "origami_haptics.mechanism._batch_ik"):
        "the box search's one-loop reach test (held to evaluate_poses by tests/test_workspace_fused.py)",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._jacobian_kernels"): "batched design objectives",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._singularity_kernels"): "batched design objectives",
    ("origami_haptics.design.evaluate", "origami_haptics.mechanism._statics_kernels"): "batched design objectives",
    ("origami_haptics.control._tick_kernels", "origami_haptics.mechanism._fk_kernels"): "the tick's FK fallback",
    ("origami_haptics.control._tick_kernels", "origami_haptics.mechanism._ik_kernels"): "the tick's statics IK",
    ("origami_haptics.control.tickdata", "origami_haptics.mechanism._chain_kernels"): "the packed geometry's size",
}
#: Private modules that any module of a subpackage may import, without having to (not reported as stale).
_ALLOWED_FOR_SUBPACKAGE = {
    # the compiled tick (issue 22 item 3)
    "origami_haptics.mechanism._realtime_kernels": "origami_haptics.control",
}


def _allowed_for_subpackage(crossing: tuple[str, str]) -> bool:
    importer, imported = crossing
    sub = _ALLOWED_FOR_SUBPACKAGE.get(imported)
    return sub is not None and (importer == sub or importer.startswith(sub + "."))


def _private_crossings() -> set[tuple[str, str]]:
    import ast

    found = set()
    for f in PKG.rglob("*.py"):
        parts = f.relative_to(PKG.parent).with_suffix("").parts
        mod, own = ".".join(parts), (parts[1] if len(parts) > 2 else None)
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("origami_haptics."):
                top = node.module.split(".")[1]
                if top in (own, "_util", "errors"):
                    continue
                for a in node.names:
                    path = node.module.split(".")[1:] + [a.name]
                    if any(p.startswith("_") and not p.startswith("__") for p in path):
                        found.add((mod, node.module if node.module.split(".")[-1].startswith("_")
                                   else f"{node.module}.{a.name}"))
    return found


def test_no_subpackage_reaches_into_anothers_private_code_but_the_listed_ones():
    """Kernels and private names stay in their subpackage; the listed crossings are compiled or batched callers
    that cannot go through the checked functions (each says why)."""
    extra = {c for c in _private_crossings() - set(_PRIVATE_CROSSINGS) if not _allowed_for_subpackage(c)}
    assert not extra, f"new imports of another subpackage's private code: {sorted(extra)}"
    stale = set(_PRIVATE_CROSSINGS) - _private_crossings()
    assert not stale, f"listed crossings that no longer exist (remove them): {sorted(stale)}"


def test_the_subpackage_allowance_covers_only_its_subpackage():
    assert _allowed_for_subpackage(("origami_haptics.control.haptic", "origami_haptics.mechanism._realtime_kernels"))
    assert not _allowed_for_subpackage(("origami_haptics.controlx", "origami_haptics.mechanism._realtime_kernels"))
    assert not _allowed_for_subpackage(("origami_haptics.control.haptic", "origami_haptics.mechanism._ik_kernels"))
    assert not _allowed_for_subpackage(("origami_haptics.view.app", "origami_haptics.mechanism._realtime_kernels"))


#: The compiled kernels of ``mechanism``: one module per topic beside the public module that calls it (issue 22
#: item 4; the map is in mechanism/__init__.py). A new kernel module must be added here with its public module, so
#: that neither a grab-bag of kernels nor a compatibility shim re-exporting them can appear unnoticed.
MECHANISM_KERNELS = {
    "_chain_kernels": None,  # the base every topic imports: packed geometry, the chain, 4×4 algebra, Newton
    "_ik_kernels": "ik",
    "_fk_kernels": "fk",
    "_fk_roots": "fk",  # the real roots of the FK polynomial
    "_jacobian_kernels": "jacobian",
    "_singularity_kernels": "singularity",
    "_statics_kernels": "statics",
    "_tracking_kernels": "tracking",
    "_fourbar_kernels": "fourbar",
    "_realtime_kernels": "realtime",
    "_batch_ik": None,  # for the design room and the box search: its checked functions are in the module itself
}
_MECH = PKG / "mechanism"


def _tree(path: Path):  # noqa: ANN202
    import ast

    return ast.parse(path.read_text(encoding="utf-8"))


def _compiles(path: Path) -> bool:
    """True if the module makes compiled kernels (imports the package's numba decorators, or numba itself)."""
    import ast

    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.ImportFrom) and node.module in ("origami_haptics._util.jit", "numba"):
            return True
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba" for a in node.names):
            return True
    return False


def _kernel_modules() -> set[str]:
    return {p.stem for p in _MECH.glob("_*.py") if p.stem != "__init__" and (_compiles(p) or "kernel" in p.stem)}


def test_mechanism_has_no_kernel_shim_and_its_kernels_are_the_topic_modules():
    assert not (_MECH / "_kernels.py").exists(), "mechanism/_kernels.py is back: import each kernel from its topic"
    assert not (_MECH / "_kin_kernels.py").exists(), "mechanism/_kin_kernels.py is back: kernels go by topic"
    found = _kernel_modules()
    assert found == set(MECHANISM_KERNELS), (
        f"kernel modules not in MECHANISM_KERNELS: {sorted(found - set(MECHANISM_KERNELS))}; "
        f"listed but gone: {sorted(set(MECHANISM_KERNELS) - found)}")
    for kernels, public in MECHANISM_KERNELS.items():
        assert public is None or (_MECH / f"{public}.py").exists(), f"{kernels}: no public module {public}.py"


def _defined(path: Path) -> set[str]:
    import ast

    return {n.name for n in _tree(path).body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}


def test_each_mechanism_kernel_has_one_home():
    # one owner per formula: no function is defined in two kernel modules
    seen: dict[str, str] = {}
    for mod in sorted(MECHANISM_KERNELS):
        for name in _defined(_MECH / f"{mod}.py"):
            assert name not in seen, f"{name} is defined in both {seen[name]} and {mod}"
            seen[name] = mod


def _reexports(path: Path) -> list[str]:
    """Names the module imports from a mechanism kernel module and never uses: a re-export (a shim)."""
    import ast

    tree = _tree(path)
    imported: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module.split(".")[-1] in MECHANISM_KERNELS:
                imported.update(a.asname or a.name for a in node.names)
            elif node.module == "origami_haptics.mechanism":
                imported.update(a.asname or a.name for a in node.names if a.name in MECHANISM_KERNELS)
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    return sorted(imported - used)


@pytest.mark.parametrize("path", sorted(PKG.rglob("*.py")), ids=lambda p: p.relative_to(PKG).as_posix())
def test_no_module_reexports_mechanism_kernels(path):
    assert _reexports(path) == [], f"{path.relative_to(PKG)} imports kernels it does not use (a shim?)"


def test_reexport_finder_finds_a_shim(tmp_path):
    shim = tmp_path / "shim.py"
    shim.write_text("from origami_haptics.mechanism._ik_kernels import ik_into  # noqa: F401\n"
                    "from origami_haptics.mechanism import _fourbar_kernels as FB\n")
    assert _reexports(shim) == ["FB", "ik_into"]
    user = tmp_path / "user.py"
    user.write_text("from origami_haptics.mechanism import _fourbar_kernels as FB\nFB.fb_motor\n")
    assert _reexports(user) == []
