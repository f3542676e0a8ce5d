"""Every module of the kit imports on its own, first, in a fresh interpreter.

A module that imports a sibling at its end (to re-export names) and is imported by that
sibling at its top is fine when the sibling comes first and circular when it does not;
a full test run, which imports everything in some order, never sees the second case.
"""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_SCRIPT = """
import importlib, json, sys
failed = {}
for name in json.loads(sys.argv[1]):
    for mod in [m for m in sys.modules if m == "actionkit" or m.startswith("actionkit.")]:
        del sys.modules[mod]  # jax, flax, numpy stay loaded: each import is quick
    try:
        importlib.import_module(name)
    except Exception as err:
        failed[name] = f"{type(err).__name__}: {err}"
print(json.dumps(failed))
"""


def _modules() -> list[str]:
    out = []
    for path in sorted((ROOT / "actionkit").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":  # runs the command line when imported
            continue
        out.append(".".join(p for p in parts if p != "__init__"))
    return out


def test_every_module_imports_first_on_its_own():
    names = _modules()
    assert "actionkit.actor.files" in names and len(names) > 50
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(names)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600,
                          env={"PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu",
                               "PATH": "/usr/bin:/bin",
                               "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"})  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    failed = json.loads(proc.stdout.strip().splitlines()[-1])
    assert failed == {}, failed
