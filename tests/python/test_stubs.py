"""The type stubs (__init__.pyi) and the extension name the same API, and everything is documented."""
import ast
import inspect
import pathlib

import swept

STUB = pathlib.Path(swept.__file__).with_name("__init__.pyi")
ALIASES = {"ArrayF32", "ArrayF64", "ArrayI32", "ArrayU32", "ArrayLike", "Segment", "Motion"}


def stub_names():
    tree = ast.parse(STUB.read_text())
    names, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} | {
                n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
        elif isinstance(node, ast.FunctionDef):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets)
    return names - ALIASES, members


def test_stubs_and_module_agree():
    names, members = stub_names()
    public = {n for n in dir(swept._swept) if not n.startswith("_")}
    assert names == public, f"only in stubs: {names - public}; only in module: {public - names}"
    for cls, ms in members.items():
        obj = getattr(swept, cls)
        if cls in ("InfeasibleMotion", "ServiceError"):
            continue  # their attributes are set on each raised instance
        missing = {m for m in ms if m != "__init__" and not hasattr(obj, m)}
        assert not missing, f"{cls}: {missing} in the stubs but not the module"
        real = {m for m in vars(obj) if not m.startswith("_")}
        assert not real - ms, f"{cls}: {real - ms} in the module but not the stubs"


def test_every_public_object_has_a_docstring():
    for name in dir(swept._swept):
        if name.startswith("_") or name.startswith("HAVE_"):
            continue
        obj = getattr(swept, name)
        assert obj.__doc__ and len(obj.__doc__.strip()) > 10, name
    assert "Conventions" in swept.__doc__ and "Errors" in swept.__doc__
    assert "Algorithm 1" in inspect.getdoc(swept.GccNn)
