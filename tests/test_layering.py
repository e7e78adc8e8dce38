"""Dependencies point one way: floors, no circle, no arrow back up (docs/architecture.md).

The import graph is read from the source: every ``import`` and ``from ... import``
anywhere in a module (lazy ones inside functions included) and every string that names a
package module (``importlib`` tables such as ``contband._PUBLIC``). An *upward arrow*
is an import of a module on the same or a higher floor than the importer (floors of the
top-level parts, and inner floors of ``analyses/``, ``io/`` and ``systems/``) or of a
package's own ``__init__`` from inside that package; a *circle* is a set of modules that import each
other (a strongly connected component).
"""

import ast
import functools
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "contband"
DOCS = ROOT.parent / "docs"

#: The floors of the top-level parts, lowest first: a part imports only lower floors.
#: ``<top>`` is ``contband/__init__.py``, the public names (imported on first use).
FLOORS = [
    ["_version", "_core", "quantities", "references"],
    ["continuation", "execution", "systems"],
    ["discretizations"],
    ["analyses"],
    ["io", "plotting"],
    ["<top>"],
    ["paper"],
    ["cli"],
]
#: Inner floors (module names relative to the package, lowest first): every module of the
#: package is on exactly one, and imports only modules of the package on lower floors.
INNER_FLOORS = {
    "_core": [
        ["__init__", "errors", "status", "protocols", "interrupts", "schur",
         "scope"],                                      # leaves; runs
        ["checks", "resources", "banded", "symmetric",  # checks, memory; level LU;
         "pencil", "bordered"],                         # checked symmetric solves;
                                                        # blocks of a pencil K - sM;
                                                        # bordered matrices, a row replaced
        ["threads", "linalg"],                          # BLAS threads; the factorizations
    ],
    "continuation": [
        ["__init__", "options", "branch", "chord"],     # settings; points; chord rules
        ["events", "corrector"],                        # what is watched; the corrector
        ["_base"],                                      # the Continuer's stepping loop
        ["pseudo_arclength", "natural"],                # the continuers
    ],
    "io": [
        ["records", "journal", "calls", "provenance"],  # the model, frames, calls, who wrote
        ["hdf5"],                                       # the layout and its format versions
        ["files"],                                      # paths, locks, atomic replacement
        ["replay"],                                     # snapshot + journal
        ["tables", "writer"],                           # reading; crash-safe writing
        ["resume", "tasks"],                            # continuing a run; running tasks
        ["archive"],                                    # write() and the public names
        ["__init__"],
    ],
    "analyses": [
        ["amplitude", "resonance", "stability", "integration", "verification",
         "harmonic_control"],                           # numerics; the control's settings
        ["problems", "limits", "shooting", "shapes",    # what is solved; budgets, stalls;
         "error_estimate"],                             # the accuracy contract's estimate
        ["control_run"],                                # the harmonic control along a run
        ["tracer"],                                     # how it is traced
        ["_common", "outputs", "switching"],            # defaults and checks; reading
        ["events", "starts"],                           # what is watched; how it starts
        ["branches"],                                   # backbones other analyses start from
        ["parameter"],                                  # a branch traced in a parameter
        ["homotopy"],                                   # starts reached by a homotopy
        ["finite_amplitude"],                           # a backbone from a finite amplitude
        ["backbone", "response", "sweep", "supercritical", "fold", "verify",
         "linear_air"],                                 # the public analyses
        ["surface"],                                    # a family of backbones over V
        ["__init__"],
    ],
    "systems": [
        ["modal", "fluid.mesh", "fluid.reduced", "fluid.ordering"],  # matrices, no model
        ["_base", "fluid.acoustic"],                    # the System protocol; the air's FE
        ["duffing", "coupled_duffing", "subharmonic", "linear", "fluid.__init__",
         "string.rotating_wave", "fluid.domain"],
        ["string.vacuum", "fluid.linear_air"],
        ["string.kirchhoff", "string.__init__", "fluid.band"],
        ["fluid.modal_state"],
        ["__init__"],
    ],
}
#: Circles that remain, each named with the step that removes it. Nothing else may
#: appear; when one is gone the test asks for its entry to be deleted.
ALLOWED_CIRCLES: dict[str, set[str]] = {}
#: Upward arrows that remain (importer, imported), each with its reason.
ALLOWED_UPWARD: dict[tuple[str, str], str] = {}

# package -> packages it must not import (the brief's one-way rule, kept as it was stated)
FORBIDDEN = {
    "_core": ["systems", "discretizations", "continuation", "analyses", "io", "plotting", "cli"],
    "continuation": ["systems", "discretizations", "analyses", "io", "plotting", "cli"],
    "systems": ["discretizations", "continuation", "analyses", "io", "plotting", "cli"],
    "discretizations": ["continuation", "analyses", "io", "plotting", "cli"],
    "analyses": ["io", "plotting", "cli", "execution"],
    "execution": ["systems", "discretizations", "continuation", "analyses", "io", "plotting",
                  "cli"],
}
ONLY_HERE = {"h5py": "io/hdf5.py", "pyfftw": "discretizations/_fft.py",
             "dask": "execution/dask_backend.py", "distributed": "execution/dask_backend.py",
             "matplotlib": "plotting/"}


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@functools.cache
def graph(root: pathlib.Path = ROOT) -> dict[str, set[str]]:
    """Module -> modules it imports: ``io.archive``, ``io.__init__``, ``__init__`` (the top)."""
    files = {".".join(f.relative_to(root).with_suffix("").parts): f
             for f in root.rglob("*.py")}

    def resolve(dotted: str) -> str | None:
        parts = dotted.split(".")[1:]  # without "contband"
        while True:
            name = ".".join(parts)
            if name in files and not (root / pathlib.Path(*parts)).is_dir():
                return name
            init = ".".join(parts + ["__init__"])
            if init in files:
                return init
            if not parts:
                return None
            parts = parts[:-1]

    out: dict[str, set[str]] = {}
    for name, f in files.items():
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                targets = [f"{node.module}.{a.name}" for a in node.names]
            elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and re.fullmatch(r"contband(\.\w+)+", node.value)):
                targets = [node.value]  # a module named for importlib
            for t in targets:
                if t.split(".")[0] == "contband":
                    r = resolve(t)
                    if r is not None and r != name:
                        deps.add(r)
        out[name] = deps
    return out


def part(name: str) -> str:
    """The top-level part of a module (``<top>`` for ``contband/__init__.py``)."""
    return "<top>" if name == "__init__" else name.split(".")[0]


def circles(g: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in g:
        if root in index:
            continue
        work = [(root, iter(sorted(g[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(comp)
    return out


def _floor_of() -> dict[str, int]:
    return {p: i for i, floor in enumerate(FLOORS) for p in floor}


def _inner_floor(name: str) -> tuple[str, int] | None:
    pkg, _, rest = name.partition(".")
    floors = INNER_FLOORS.get(pkg)
    if floors is None or not rest:
        return None
    for i, floor in enumerate(floors):
        if rest in floor:
            return pkg, i
    return pkg, -1


def upward_arrows(g: dict[str, set[str]]) -> list[tuple[str, str, str]]:
    """Every import that goes up: ``(importer, imported, why)``."""
    floor = _floor_of()
    out = []
    for a, deps in sorted(g.items()):
        for b in sorted(deps):
            pa, pb = part(a), part(b)
            if pa != pb:
                if pa in floor and pb in floor and floor[pb] >= floor[pa]:
                    out.append((a, b, f"part {pa} (floor {floor[pa]}) imports {pb} "
                                      f"(floor {floor[pb]})"))
                continue
            if b.endswith("__init__") and a.startswith(b[:-len("__init__")]) \
                    and not a.endswith("__main__"):
                out.append((a, b, "a module imports its own package's __init__"))
                continue
            fa, fb = _inner_floor(a), _inner_floor(b)
            if fa is not None and fb is not None and fa[1] >= 0 and fb[1] >= 0 \
                    and fb[1] >= fa[1]:
                out.append((a, b, f"{pa}/ floor {fa[1]} imports floor {fb[1]}"))
    return out


def test_every_part_and_inner_module_is_on_a_floor():
    g = graph()
    floor = _floor_of()
    parts = {part(m) for m in g}
    assert parts <= set(floor), f"parts on no floor: {sorted(parts - set(floor))}"
    for pkg, floors in INNER_FLOORS.items():
        placed = [m for f in floors for m in f]
        assert len(placed) == len(set(placed)), f"{pkg}: a module on two floors"
        have = {m.partition(".")[2] for m in g if part(m) == pkg}
        assert have == set(placed), (f"{pkg}/: modules on no floor {sorted(have - set(placed))}"
                                     f", floors naming no module {sorted(set(placed) - have)}")


def test_no_upward_arrow():
    """0 upward arrows besides the named allowances (there were 4 and a circle's worth in
    analyses/ before issue 20: io/archive -> the package top, resume <-> archive, linear
    <-> _base, dask_backend -> execution)."""
    found = upward_arrows(graph())
    extra = [f"{a} -> {b}: {why}" for a, b, why in found if (a, b) not in ALLOWED_UPWARD]
    assert not extra, "arrows back up:\n  " + "\n  ".join(extra)
    stale = set(ALLOWED_UPWARD) - {(a, b) for a, b, _ in found}
    assert not stale, f"gone, delete from ALLOWED_UPWARD: {sorted(stale)}"


def test_no_circle_besides_the_named_ones():
    found = circles(graph())
    allowed = list(ALLOWED_CIRCLES.values())
    extra = [sorted(c) for c in found if c not in allowed]
    assert not extra, f"import circles: {extra}"
    stale = [k for k, c in ALLOWED_CIRCLES.items() if c not in found]
    assert not stale, f"gone, delete from ALLOWED_CIRCLES: {stale}"


def test_the_counter_sees_circles_and_upward_arrows():
    """The graph reader and the two counts on a small tree with one of each."""
    fake = {"io.__init__": set(), "io.records": {"io.archive"}, "io.archive": {"io.records"},
            "io.hdf5": {"__init__"}, "__init__": {"io.archive"}}
    assert circles(fake) == [{"io.records", "io.archive"}]
    arrows = {(a, b) for a, b, _ in upward_arrows(fake)}
    assert arrows == {("io.records", "io.archive"), ("io.hdf5", "__init__")}
    g = graph()
    assert "io.archive" in g["__init__"]  # contband._PUBLIC names it for importlib
    assert "io.tasks" in g["io.archive"]  # a moved name, imported on first use
    assert "_core.threads" in g["systems.modal"]  # a plain import


@pytest.mark.parametrize("pkg", list(FORBIDDEN))
def test_no_upward_imports(pkg):
    for f in (ROOT / pkg).rglob("*.py"):
        for mod in _imports(f):
            for bad in FORBIDDEN[pkg]:
                assert not mod.startswith(f"contband.{bad}"), f"{f} imports {mod}"


def test_heavy_dependencies_live_in_one_module():
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT).as_posix()
        for mod in _imports(f):
            for dep, home in ONLY_HERE.items():
                if mod.split(".")[0] == dep and not rel.startswith(home):
                    pytest.fail(f"{rel} imports {dep}; only {home} may")


def test_import_loads_no_heavy_dependency():
    """``import contband`` costs numpy, scipy.linalg and scipy.sparse only: h5py, pyfftw
    (and through it dask), matplotlib, scipy.optimize and scipy.fft (with scipy.special) load
    when an archive, an FFT, a plot, a root or a harmonic balance is needed."""
    code = ("import sys, contband; print(' '.join(m for m in ('h5py', 'pyfftw', 'dask', "
            "'distributed', 'matplotlib', 'scipy.optimize', 'scipy.fft', 'scipy.special') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == []
    # the first FFT loads pyfftw, still without dask
    code = ("import sys, numpy as np; from contband.discretizations import _fft; "
            "_fft.rfft(np.ones((64, 2))); print('pyfftw' in sys.modules, 'dask' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["True", "False"]


# -- sizes ------------------------------------------------------------------------------------
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80  # code lines, the docstring not counted
#: Over the limits until the later steps of issue 20 split them (nothing new may appear).
LARGE_MODULES: set[str] = set()
LONG_FUNCTIONS: set[str] = set()
#: A longer function says why in its docstring, in these words.
REASON = re.compile(r"over 80 lines", re.IGNORECASE)


def sizes(root: pathlib.Path = ROOT):
    """``(module lines, {module: lines}, {module:function: code lines})``."""
    modules, functions = {}, {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).as_posix()
        text = f.read_text()
        modules[rel] = len(text.splitlines())
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                doc = ast.get_docstring(node, clean=False)
                n = node.end_lineno - node.lineno + 1
                if doc is not None:
                    n -= node.body[0].end_lineno - node.body[0].lineno + 1
                if REASON.search(doc or ""):
                    continue
                key = f"{rel}:{node.name}"
                functions[key] = max(n, functions.get(key, 0))
    return modules, functions


def stale_size_allowances(modules: dict, functions: dict, large=None, long=None) -> list[str]:
    """Entries of LARGE_MODULES / LONG_FUNCTIONS no longer over the limits (or gone)."""
    large = LARGE_MODULES if large is None else large
    long = LONG_FUNCTIONS if long is None else long
    stale = [m for m in sorted(large) if modules.get(m, 0) <= MAX_MODULE_LINES]
    stale += [f for f in sorted(long) if functions.get(f, 0) <= MAX_FUNCTION_LINES]
    return stale


def test_a_size_allowance_no_longer_needed_is_reported():
    """The staleness check on made-up allowances and sizes: a module split below 600 lines
    and a function shortened (or given its reason) are reported."""
    large, long = {"a.py", "b.py"}, {"a.py:f", "b.py:g"}
    modules = {m: MAX_MODULE_LINES + 1 for m in large}
    functions = {f: MAX_FUNCTION_LINES + 1 for f in long}
    assert stale_size_allowances(modules, functions, large, long) == []
    modules["b.py"] = MAX_MODULE_LINES
    del functions["a.py:f"]  # shortened below the limit, or its docstring says why
    assert stale_size_allowances(modules, functions, large, long) == ["b.py", "a.py:f"]


def test_no_module_over_600_lines_and_no_function_over_80():
    modules, functions = sizes()
    stale = stale_size_allowances(modules, functions)
    assert not stale, f"no longer over the limits, delete from the allowances: {stale}"
    big = {m for m, n in modules.items() if n > MAX_MODULE_LINES}
    assert big <= LARGE_MODULES, f"modules over {MAX_MODULE_LINES} lines: " + ", ".join(
        f"{m} ({modules[m]})" for m in sorted(big - LARGE_MODULES))
    long = {f for f, n in functions.items() if n > MAX_FUNCTION_LINES}
    assert long <= LONG_FUNCTIONS, (
        f"functions over {MAX_FUNCTION_LINES} code lines without 'over 80 lines' and a "
        "reason in the docstring: "
        + ", ".join(f"{f} ({functions[f]})" for f in sorted(long - LONG_FUNCTIONS)))


# -- reading private members ----------------------------------------------------------------
def test_stability_reads_only_public_members_of_the_discretization():
    """analyses/stability.py uses ``HarmonicBalance`` through its public members only."""
    tree = ast.parse((ROOT / "analyses" / "stability.py").read_text())
    private = sorted({f"{node.value.id}.{node.attr}" for node in ast.walk(tree)
                      if isinstance(node, ast.Attribute) and node.attr.startswith("_")
                      and not node.attr.startswith("__")
                      and (isinstance(node.value, ast.Name) and node.value.id.startswith("hb")
                           or isinstance(node.value, ast.Attribute)
                           and node.value.attr == "hb")})
    assert private == []


# -- the architecture map -----------------------------------------------------------------------
def test_the_architecture_map_names_every_module_and_only_existing_ones():
    """docs/architecture.md: every module of the package is on the map, and every module it
    names exists; its floors are the ones this test enforces."""
    text = (DOCS / "architecture.md").read_text()
    named = {n.removeprefix("contband/")
             for n in re.findall(r"`((?:[\w.]+/)*[\w]+\.py)`", text)
             if not n.startswith("tests/")}
    files = {f.relative_to(ROOT).as_posix() for f in ROOT.rglob("*.py")}
    missing = sorted(f for f in files if f not in named and not f.endswith("__init__.py")
                     and not f.endswith("__main__.py"))
    assert not missing, f"modules not on docs/architecture.md: {missing}"
    ghosts = sorted(n for n in named if n not in files)
    assert not ghosts, f"docs/architecture.md names modules that do not exist: {ghosts}"
    # the floors of the top-level parts, listed in the map's table, lowest first
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", text, flags=re.MULTILINE)
    listed = [sorted(p.strip().strip("`").rstrip("/") for p in parts.split(","))
              for _, parts in rows]
    assert listed == [sorted(f) for f in FLOORS]


# -- the call trace of a public analysis ----------------------------------------------------
#: A module of analyses/ called again while it is on the stack below another module, with
#: the reason (nothing else may appear). (Limits.check reads the properties of
#: HarmonicControl, in harmonic_control.py below it since issue 20 split tracer.py.)
ALLOWED_REENTRIES: dict[tuple[str, str], str] = {}
#: Modules whose objects are handed down and called from below (a call up by design).
PASSED_DOWN = {"analyses.problems": "the problem (residual, Jacobian) goes to the continuers "
                                    "and diagnostics"}


def _call_trace(fn):
    """``(entries, reentries)`` of the package's modules while ``fn()`` runs.

    ``entries[(callee, caller)]`` counts calls into a module from another module of the
    package; ``reentries`` the calls into a module already on the stack below the caller.
    """
    import collections

    import contband

    # the package that runs (an installed copy in a clean clone's venv, not the tree)
    root = str(pathlib.Path(contband.__file__).parent) + "/"
    entries, reentries, stack = collections.Counter(), collections.Counter(), []

    def module(frame):
        f = frame.f_code.co_filename
        return f[len(root):-3].replace("/", ".") if f.startswith(root) else None

    def profile(frame, event, arg):
        if event not in ("call", "return"):
            return
        m = module(frame)
        if m is None:
            return
        if event == "return":
            stack.pop()
            return
        caller = stack[-1] if stack else None
        if caller is not None and m != caller:
            entries[(m, caller)] += 1
            if m in stack:
                reentries[(m, caller)] += 1
        stack.append(m)

    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return entries, reentries


def test_backbone_passes_each_analysis_module_once_going_down():
    """``backbone(system, ...)``: the public analysis is entered once, composes a linear
    backbone (branches) which takes its start (starts) and events (events) once each and
    runs the tracer; no module of analyses/ is re-entered from below (before issue 20 the
    events defined in backbone.py were called back into it 63 times per string backbone)."""
    import contband as cb
    from contband.analyses.backbone import backbone

    entries, reentries = _call_trace(lambda: backbone(cb.Duffing(k3=1.0), (0.0, 1.0)))
    into = {}
    for (callee, caller), n in entries.items():
        if callee.startswith("analyses.") and caller.startswith("analyses."):
            into.setdefault(callee, {})[caller] = n
    assert sum(n for (m, _), n in entries.items() if m == "analyses.backbone") == 1
    assert into["analyses.branches"] == {"analyses.backbone": 1}
    assert into["analyses.starts"] == {"analyses.branches": 1}
    assert into["analyses.events"] == {"analyses.branches": 1}
    analyses_floor = {m: i for i, f in enumerate(INNER_FLOORS["analyses"]) for m in f}
    for callee, callers in into.items():  # every call between analyses modules goes down
        for caller in callers:
            c, m = caller.partition(".")[2], callee.partition(".")[2]
            assert analyses_floor[m] < analyses_floor[c] or callee in PASSED_DOWN or (
                callee, caller) in ALLOWED_REENTRIES, f"{caller} calls up into {callee}"
    extra = {k: n for k, n in reentries.items()
             if k[0].startswith("analyses.") and k not in ALLOWED_REENTRIES}
    assert not extra, f"analyses modules re-entered from below: {extra}"
    stale = [k for k in ALLOWED_REENTRIES if k not in reentries]
    assert not stale, f"gone, delete from ALLOWED_REENTRIES: {stale}"


def test_the_continuers_private_corrector_is_used_inside_continuation_only():
    """Analyses use the public ``start``/``correct``/``tangent``/``advance`` of a continuer.

    The private ``_newton``, ``_tangent`` and ``_step_impl`` are the continuers' own
    (their counters, chord rules and failure handling may change with them); outside
    ``continuation/`` they are called on ``self`` only (a subclass's own).
    """
    private = {"_newton", "_tangent", "_step_impl"}
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.relative_to(ROOT).parts[0] == "continuation":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr in private
                    and not (isinstance(node.value, ast.Name) and node.value.id == "self")):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    assert not found, "private continuer methods called from outside:\n  " + "\n  ".join(found)
