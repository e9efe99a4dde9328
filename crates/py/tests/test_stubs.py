"""The hand-written stubs and the docstrings cover every public name."""

import ast
import inspect
import pathlib
import subprocess
import sys
import textwrap

import pytest

import handsynth as hs
from handsynth import _native

PKG = pathlib.Path(hs.__file__).parent


def stub_names():
    tree = ast.parse((PKG / "_native.pyi").read_text(encoding="utf-8"))
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {
                n.name for n in node.body if isinstance(n, (ast.FunctionDef, ast.AnnAssign)) and hasattr(n, "name")
            } | {n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        elif isinstance(node, ast.ImportFrom) and node.module == "handsynth":
            # module-level functions typed by their wrappers in __init__.py
            top.update(a.asname or a.name for a in node.names)
    return top, members


def public(obj):
    return {n for n in dir(obj) if not n.startswith("_")}


def test_package_files_are_installed():
    assert (PKG / "py.typed").is_file()
    assert (PKG / "_native.pyi").is_file()
    # the installed package is the one under test, not a source folder
    assert "site-packages" in str(PKG) or "dist-packages" in str(PKG), PKG


def test_every_native_name_is_in_the_stub():
    top, members = stub_names()
    missing = public(_native) - top
    assert not missing, f"missing from _native.pyi: {sorted(missing)}"
    extra = top - public(_native) - {"__version__"}
    assert not extra, f"in _native.pyi but not in the module: {sorted(extra)}"
    for cls in [getattr(_native, n) for n in top if isinstance(getattr(_native, n, None), type)]:
        if issubclass(cls, BaseException):
            continue
        missing = public(cls) - members[cls.__name__]
        assert not missing, f"{cls.__name__}: missing from the stub: {sorted(missing)}"
        extra = members[cls.__name__] - public(cls) - {n for n in members[cls.__name__] if n.startswith("__")}
        assert not extra, f"{cls.__name__}: in the stub but not in the class: {sorted(extra)}"


def test_every_public_name_has_a_docstring():
    undocumented = []
    for name in hs.__all__:
        obj = getattr(hs, name)
        if isinstance(obj, (int, float, str)):
            continue
        if not (obj.__doc__ or "").strip():
            undocumented.append(name)
        if isinstance(obj, type) and not issubclass(obj, BaseException):
            for m in public(obj):
                if not (getattr(obj, m).__doc__ or "").strip():
                    undocumented.append(f"{name}.{m}")
    assert not undocumented, undocumented


def test_module_functions_have_typed_signatures():
    for name in hs.__all__:
        obj = getattr(hs, name)
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            assert sig.return_annotation is not inspect.Signature.empty, name
            for p in sig.parameters.values():
                assert p.annotation is not inspect.Parameter.empty, f"{name}({p.name})"
            assert obj.__doc__ == getattr(_native, name).__doc__


def test_wrappers_have_the_native_parameters():
    """The typed wrappers and the native functions cannot drift apart: same parameter names,
    same kinds (positional, keyword-only), read from the native ``__text_signature__``. A
    native ``**options`` (solve's) stands for the library's option names, in their order
    (``NAME_option_docs()``), which the wrapper declares as keywords before the others."""
    for name in hs.__all__:
        obj = getattr(hs, name)
        if not inspect.isfunction(obj):
            continue
        native = getattr(_native, name)
        assert native.__text_signature__, name
        want = []
        for p in inspect.signature(native).parameters.values():
            if p.kind is inspect.Parameter.VAR_KEYWORD:
                options = list(getattr(_native, f"{name}_option_docs")())
                at = next(i for i, (_, k) in enumerate(want) if k is inspect.Parameter.KEYWORD_ONLY)
                want[at:at] = [(o, inspect.Parameter.KEYWORD_ONLY) for o in options]
            else:
                want.append((p.name, p.kind))
        got = [(p.name, p.kind) for p in inspect.signature(obj).parameters.values()]
        assert got == want, f"{name}: wrapper {got}, native {want}"


def test_solve_options_are_documented_by_the_library():
    """solve's keywords have one line each from the library's option table; its docstring
    stays short and points there."""
    docs = hs.solve_option_docs()
    params = [p for p in inspect.signature(hs.solve).parameters if p not in ("task", "model", "progress")]
    assert list(docs) == params
    assert all(d.strip() for d in docs.values())
    assert "solve_option_docs" in hs.solve.__doc__ and len(hs.solve.__doc__.splitlines()) < 15
    for linear in ("schur", "schur-qr", "dense"):
        assert f'"{linear}"' in docs["linear"]


# Bounds on help(handsynth), in lines: 1,468 when solve's docstring held a paragraph per
# option, 1,328 with the option lines in solve_option_docs() (functions 346; the classes'
# methods and properties are about 950, each documented where it is).
FUNCTIONS_LINES = 360
PACKAGE_LINES = 1350


def test_help_of_the_package_is_bounded():
    """help(handsynth) does not grow back by every option's paragraph; and dir() lists the
    API, not the modules imported for the annotations."""
    import pydoc

    text = pydoc.render_doc(hs, renderer=pydoc.plaintext)
    funcs = text[text.index("\nFUNCTIONS\n"):text.index("\nDATA\n")]
    assert len(funcs.splitlines()) < FUNCTIONS_LINES, len(funcs.splitlines())
    assert len(text.splitlines()) < PACKAGE_LINES, len(text.splitlines())
    names = dir(hs)
    for helper in ("np", "os", "types", "inspect", "Any", "Dict", "Optional", "Union", "annotations"):
        assert helper not in names, helper
    assert set(hs.__all__) <= set(names)


def test_help_of_solve_ga_shows_types_and_docs():
    out = subprocess.run(
        [sys.executable, "-c", "import handsynth; help(handsynth.solve_ga)"],
        capture_output=True, text=True, check=True,
    ).stdout
    assert "solve_ga(task: 'Task', *, init: 'Union[str, TreeModel]' = 'random', population: 'int' = 20" in out, out
    assert "progress: 'Optional[GaProgressCallback]' = None) -> 'GaResult'" in out, out
    for phrase in ("hybrid", "Parameters", "time_limit : float, optional", "KeyboardInterrupt", "Returns"):
        assert phrase in out, phrase
    doc = hs.solve_ga.__doc__
    params = [p for p in inspect.signature(hs.solve_ga).parameters if p != "task"]
    missing = [p for p in params if f"\n{p} : " not in doc]
    assert not missing, f"undocumented parameters of solve_ga: {missing}"


def test_help_shows_types_and_docs():
    out = subprocess.run(
        [sys.executable, "-c", "import handsynth; help(handsynth.fk_all)"],
        capture_output=True, text=True, check=True,
    ).stdout
    assert "fk_all(model: 'TreeModel', q: 'ArrayLike') -> 'NDArray[np.float64]'" in out, out
    assert "Forward kinematics" in out, out


def test_mypy_strict_on_the_package(tmp_path):
    """The wrappers are consistent with the stubs of the native module they call."""
    mypy = pytest.importorskip("mypy.api")
    stdout, _, code = mypy.run(["-p", "handsynth", "--strict", "--no-incremental", "--cache-dir", str(tmp_path / "c")])
    assert code == 0, stdout


def test_mypy_accepts_the_stubs(tmp_path):
    mypy = pytest.importorskip("mypy.api")
    src = tmp_path / "use.py"
    src.write_text(textwrap.dedent('''
        import numpy as np
        import handsynth as hs
        m: hs.TreeModel = hs.nominal_hand()
        poses: np.ndarray = hs.fk_all(m, np.zeros(m.dof))
        q: hs.DualQuat = hs.DualQuat.from_matrix(poses[0]) * hs.DualQuat()
        angle, dist = hs.pose_distance(q, q)
        n: int = m.dof
        t: hs.Task = hs.generate_task(m.select_branches(["index", "middle"]), poses=45)
        r: hs.GaResult = hs.solve_ga(t, generations=1, init=m, progress=lambda d: d["generation"] > 3)
        best: float = r.history["best_error"].min()
        k: int = r.solutions[0].hits if r.solutions else 0
        bad: int = hs.nominal_hand()
    '''))
    stdout, _, code = mypy.run([str(src), "--no-incremental", "--cache-dir", str(tmp_path / "c")])
    # exactly the one deliberate error: the stubs are read and are consistent
    assert code == 1, stdout
    assert stdout.count("error:") == 1, stdout
    assert 'has type "TreeModel", variable has type "int"' in stdout, stdout
