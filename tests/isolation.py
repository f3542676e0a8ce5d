"""Run hostile-input cases in a fresh interpreter, so a crash fails one test.

A segfault, an abort (``double free``), a hang or a runaway allocation inside a
loader would take the whole pytest run down with it. :func:`run_isolated`
executes a snippet in a subprocess with a time limit and an address-space
limit, and reports how it ended: the exception it raised (type, its base
classes, message), normal completion, or death by signal / timeout.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

_MARK = "@@ISOLATED-RESULT@@"
_ROOT = Path(__file__).resolve().parent.parent

_TEMPLATE = """\
import json, resource, sys
_LIMIT = {memory}
if _LIMIT is not None:  # set here, not in a preexec_fn: forking a JAX process warns
    resource.setrlimit(resource.RLIMIT_AS, (_LIMIT, _LIMIT))
try:
{body}
    _out = {{"raised": None}}
except BaseException as _err:  # report every ending, KeyboardInterrupt included
    _out = {{
        "raised": type(_err).__name__,
        "mro": [c.__name__ for c in type(_err).__mro__],
        "message": str(_err)[:4000],
    }}
sys.stdout.write("\\n{mark}" + json.dumps(_out) + "\\n")
"""


@dataclasses.dataclass
class Outcome:
    """How an isolated snippet ended."""

    returncode: int | None  # None: killed after the time limit
    raised: str | None  # exception type name, or None when it completed
    bases: list[str]  # the exception type's MRO names
    message: str
    stdout: str
    stderr: str

    @property
    def crashed(self) -> bool:
        return self.returncode is None or self.returncode != 0

    def describe(self) -> str:
        if self.returncode is None:
            return "timed out (hang)"
        if self.returncode < 0:
            return f"killed by signal {-self.returncode} (crash)\nstderr:\n{self.stderr[-3000:]}"
        if self.returncode != 0:
            return f"exited {self.returncode}\nstderr:\n{self.stderr[-3000:]}"
        return f"raised {self.raised}: {self.message}" if self.raised else "completed"

    def assert_refused(self, base: str = "ValueError", *fragments: str) -> None:
        """Assert it raised an exception deriving from ``base`` whose message has ``fragments``."""
        assert not self.crashed, self.describe()
        assert self.raised is not None, f"accepted the input ({self.describe()})"
        assert base in self.bases, f"expected a {base}, got {self.describe()}"
        for frag in fragments:
            assert frag in self.message, f"message lacks {frag!r}: {self.message}"


def run_isolated(snippet: str, *, timeout: float = 120.0, memory_gib: float | None = 6.0,
                 env: dict | None = None) -> Outcome:  # fmt: skip
    """Run ``snippet`` (Python source) in a new interpreter and say how it ended.

    Args:
      snippet: code to run; an exception escaping it is reported, not raised.
      timeout: seconds before the process is killed and reported as a hang.
      memory_gib: address-space limit (``RLIMIT_AS``), so an allocation the
        input declares fails fast instead of swapping; ``None`` for none.
      env: extra environment variables.
    """
    body = textwrap.indent(textwrap.dedent(snippet), "    ")
    memory = None if memory_gib is None else int(memory_gib * 2**30)
    source = _TEMPLATE.format(body=body, mark=_MARK, memory=memory)

    full_env = {**os.environ, "PYTHONPATH": str(_ROOT), "JAX_PLATFORMS": "cpu", **(env or {})}
    try:
        proc = subprocess.run(
            [sys.executable, "-c", source], capture_output=True, text=True, timeout=timeout,
            env=full_env, cwd=str(_ROOT),
        )  # fmt: skip
    except subprocess.TimeoutExpired as err:
        out = err.stdout.decode() if isinstance(err.stdout, bytes) else (err.stdout or "")
        errs = err.stderr.decode() if isinstance(err.stderr, bytes) else (err.stderr or "")
        return Outcome(None, None, [], "", out, errs)
    result = {"raised": None, "mro": [], "message": ""}
    for line in proc.stdout.splitlines():
        if line.startswith(_MARK):
            result = json.loads(line[len(_MARK) :])
    return Outcome(
        proc.returncode, result.get("raised"), result.get("mro", []), result.get("message", ""),
        proc.stdout, proc.stderr,
    )  # fmt: skip
