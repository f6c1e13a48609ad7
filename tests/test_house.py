"""House rules that CI enforces: lint, format, types, import layers, one JSBSim module, fast --help,
one version, complete numpydoc docstrings on the decision layer and the mission/formation interfaces."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import subprocess
import sys
import typing

import pytest
from conftest import REPO

import uavsim


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True, timeout=600
    )


def test_ruff_lint_clean():
    r = _run("ruff", "check", "--no-cache", ".")
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]


def test_ruff_format_clean():
    r = _run("ruff", "format", "--check", "--no-cache", ".")
    assert r.returncode == 0, "run `ruff format .`:\n" + r.stdout[-4000:]


def test_mypy_clean():
    r = _run("mypy")  # files and options: [tool.mypy] in pyproject.toml
    assert r.returncode == 0, r.stdout[-6000:]


def test_import_contracts_kept():
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0 and "broken" not in r.stdout.replace("0 broken", ""), r.stdout[-4000:]


def test_only_the_airframe_family_imports_jsbsim():
    # The airframe facade (uavsim/flight/airframe.py) composes the uavsim/flight/jsbsim_*.py
    # parts; they, and nothing else, call JSBSim (README, "Layout").
    importers = []
    for path in list((REPO / "uavsim").rglob("*.py")) + list((REPO / "decision").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            if any(n == "jsbsim" or n.startswith("jsbsim.") for n in names):
                importers.append(str(path.relative_to(REPO)))
    assert importers, "nothing imports jsbsim?"
    assert all(re.fullmatch(r"uavsim/flight/jsbsim_\w+\.py", p) for p in importers), importers


#: House style: no class over this many lines (build big behaviour from small injected parts).
MAX_CLASS_LINES = 400


def _long_classes(paths, root, limit: int = MAX_CLASS_LINES) -> list[str]:
    """``"path:Class N lines"`` for every class (nested ones too) spanning more than ``limit`` lines."""
    out = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                n = node.end_lineno - first + 1
                if n > limit:
                    out.append(f"{path.relative_to(root)}:{node.name} {n} lines")
    return out


def test_no_class_over_400_lines():
    paths = sorted(list((REPO / "uavsim").rglob("*.py")) + list((REPO / "decision").rglob("*.py")))
    assert len(paths) > 50
    too_long = _long_classes(paths, REPO)
    assert not too_long, f"classes over {MAX_CLASS_LINES} lines (split them into injected parts): {too_long}"


def test_class_length_check_counts_decorators_and_nested_classes(tmp_path):
    # The check itself must be able to fail: a 401-line class and a nested long class are caught.
    body = "\n".join(f"    x{i} = {i}" for i in range(399))
    (tmp_path / "a.py").write_text(f"@dataclass\nclass Big:\n{body}\n")  # decorator + 1 + 399 = 401
    (tmp_path / "b.py").write_text(f"class Small:\n{body}\n")  # 400: allowed
    inner = "\n".join(f"        y{i} = {i}" for i in range(401))
    (tmp_path / "c.py").write_text(f"def f():\n    class Inner:\n{inner}\n")
    got = _long_classes(sorted(tmp_path.glob("*.py")), tmp_path, 400)
    assert got == ["a.py:Big 401 lines", "c.py:Inner 402 lines"], got


def test_help_imports_no_heavy_package():
    # A wall-clock bound would be flaky on a shared machine; what makes --help slow is importing these.
    code = (
        "import sys, contextlib, io\n"
        "from uavsim.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
        "print(sorted(m for m in ('control', 'matplotlib', 'jsbsim', 'scipy', 'pymavlink', 'mcap') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout


@pytest.mark.parametrize("module", ["uavsim", "uavsim.cli"])
def test_python_dash_m_is_the_console_script(module):
    r = subprocess.run(
        [sys.executable, "-m", module, "--help"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: uavsim"), r.stdout[:200]


def test_tune_option_defaults_match_the_design_module():
    from uavsim.cli import tune as cli_tune
    from uavsim.tuning.design import DEFAULT_GUIDANCE_DT_S, Targets
    from uavsim.tuning.flying_qualities import CATEGORIES

    assert (cli_tune.GM_DB_DEFAULT, cli_tune.PM_DEG_DEFAULT, cli_tune.OVERSHOOT_PCT_DEFAULT) == (
        Targets.gm_db,
        Targets.pm_deg,
        Targets.overshoot_pct,
    )
    assert cli_tune.CATEGORY_CHOICES == tuple(CATEGORIES)
    assert cli_tune.GUIDANCE_DT_S_DEFAULT == DEFAULT_GUIDANCE_DT_S


def test_version_has_one_home():
    text = (REPO / "pyproject.toml").read_text()
    assert re.search(r"^version\s*=\s*\"", text, re.M) is None, "the version lives in uavsim/__init__.py only"
    assert 'version = { attr = "uavsim.__version__" }' in text
    assert re.fullmatch(r"\d+\.\d+\.\d+", uavsim.__version__)


def test_license_matches_pyproject():
    assert 'license = { text = "MIT" }' in (REPO / "pyproject.toml").read_text()
    assert (REPO / "LICENSE").read_text().startswith("MIT License")


# ----------------------------------------------------------------------------------------- docstrings

_SECTION = re.compile(
    r"^\s*(Parameters|Returns|Yields|Raises|Attributes|Notes|Examples|See Also)\s*\n\s*-{3,}", re.M
)


def _sections(doc: str) -> dict[str, str]:
    out: dict[str, str] = {}
    marks = list(_SECTION.finditer(doc))
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(doc)
        out[m.group(1)] = doc[m.end() : end]
    return out


def _problems(qualname: str, fn: typing.Any) -> list[str]:
    doc = inspect.getdoc(fn) or ""
    if not doc.strip():
        return [f"{qualname}: no docstring"]
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
    secs = _sections(doc)
    out = []
    if params:
        body = secs.get("Parameters", "")
        for p in params:
            name = p.name
            if not re.search(rf"^\s*\**{re.escape(name)}\b", body, re.M) and not re.search(
                rf"^\s*[\w, ]*\b{re.escape(name)}\b[\w, ]*\s*:", body, re.M
            ):
                out.append(f"{qualname}: parameter {name!r} not in a numpydoc Parameters section")
    ret = sig.return_annotation
    returns_none = ret in (None, "None", inspect.Signature.empty) and not inspect.isgeneratorfunction(fn)
    if ret is inspect.Signature.empty:
        returns_none = True  # unannotated: mypy and the signature test cover it
    if not returns_none and "Returns" not in secs and "Yields" not in secs:
        out.append(f"{qualname}: returns {ret} but has no Returns section")
    return out


def _public_functions(modname: str):
    mod = importlib.import_module(modname)
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != modname:
            continue
        if inspect.isfunction(obj):
            yield f"{modname}.{name}", obj
        elif inspect.isclass(obj):
            for mname, meth in vars(obj).items():
                if mname.startswith("_") or not inspect.isfunction(meth):
                    continue
                yield f"{modname}.{name}.{mname}", meth


def _modules(package: str) -> list[str]:
    pkg = importlib.import_module(package)
    return [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, package + ".")]


def test_decision_public_functions_have_complete_numpydoc():
    problems = []
    for modname in _modules("decision"):
        for qualname, fn in _public_functions(modname):
            problems += _problems(qualname, fn)
    assert not problems, "\n".join(problems[:60]) + f"\n({len(problems)} in all)"


@pytest.mark.parametrize("package", ["uavsim.mission", "uavsim.formation"])
def test_mission_and_formation_interfaces_have_complete_numpydoc(package):
    problems = []
    for modname in _modules(package):
        mod = importlib.import_module(modname)
        for name, cls in vars(mod).items():
            if (
                not inspect.isclass(cls)
                or cls.__module__ != modname
                or not getattr(cls, "_is_protocol", False)
            ):
                continue
            if not (inspect.getdoc(cls) or "").strip():
                problems.append(f"{modname}.{name}: protocol without a docstring")
            for mname, meth in vars(cls).items():
                if not mname.startswith("_") and inspect.isfunction(meth):
                    problems += _problems(f"{modname}.{name}.{mname}", meth)
    assert not problems, "\n".join(problems[:60]) + f"\n({len(problems)} in all)"
