"""The machinery behind every notebook exercise: verdicts, stubs and fallbacks.

An exercise cell holds a stub and a question; the student replaces the stub.
A chapter's check (``actionkit.body.exercises``, ``actionkit.motion.exercises``)
then runs what they wrote and returns a :class:`Verdict` with one of three
statuses:

- ``"right"``: it is correct, and the message says what it got right;
- ``"not done"``: the stub is still there (``NotImplementedError``, ``None``,
  ``...``), and the message says what to do;
- ``"wrong"``: it runs but is not right yet, and the message explains the
  mistake it recognises, without revealing the answer.

What a student writes is used afterwards: :func:`Verdict.use` returns their
function (or value) when it is right and the kit's own otherwise, saying so,
so the rest of the notebook runs the same either way and shows their code at
work once it passes.

Solutions live in ``notebooks/solutions/`` (see :mod:`actionkit.notebooks`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

RIGHT, NOT_DONE, WRONG = "right", "not done", "wrong"
_PREFIX = {RIGHT: "right: ", NOT_DONE: "not done yet: ", WRONG: "not right yet: "}


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The outcome of one exercise check; prints as one line."""

    status: str
    message: str
    answer: Any = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == RIGHT

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        return _PREFIX[self.status] + self.message

    def _repr_pretty_(self, printer, cycle):  # how IPython shows it
        printer.text(str(self))

    def use(self, reference, what: str = "the kit's version"):
        """The student's answer when right, else ``reference`` (with a one-line notice).

        Args:
          reference: the kit's own function or value, used until theirs passes.
          what: how to name ``reference`` in the notice.
        """
        if self.ok:
            return self.answer
        print(f"(until yours passes, the cells below use {what})")
        return reference


def right(message: str, answer=None) -> Verdict:
    return Verdict(RIGHT, message, answer)


def not_done(message: str) -> Verdict:
    return Verdict(NOT_DONE, message)


def wrong(message: str) -> Verdict:
    return Verdict(WRONG, message)


def is_stub(value) -> bool:
    """A value the student has not filled in yet: ``None`` or ``...``."""
    return value is None or value is Ellipsis


def run_student(fn: Callable, *args, name: str | None = None) -> tuple[Any, Verdict | None]:
    """Call the student's ``fn``; return ``(result, None)``, or ``(None, verdict)``
    when it is still a stub or raises (their error is reported, never propagated)."""
    label = name or getattr(fn, "__name__", "your function")
    if not callable(fn):
        return None, not_done(f"{label} should be a function; define it in the cell above")
    try:
        return fn(*args), None
    except NotImplementedError:
        return None, not_done(f"write the body of {label} (replace the raise NotImplementedError)")
    except Exception as err:  # noqa: BLE001 - the student's code: report, don't crash the notebook
        return None, wrong(f"{label} raised {type(err).__name__}: {str(err)[:200]}")


def check_value(value, expected, *, right_message: str, hint: str, mistakes=None,
                rtol: float = 1e-9, name: str = "my_answer") -> Verdict:  # fmt: skip
    """A numeric answer, judged without giving it away.

    Args:
      value: what the student wrote (``None`` / ``...`` means not done yet).
      expected: the right number (never shown).
      right_message: what to say when it is right (it may explain the answer).
      hint: what to say for a wrong answer no ``mistakes`` entry recognises;
        a nudge at the reasoning, never the number.
      mistakes: ``{wrong value: explanation}`` for the usual slips, e.g.
        ``{468: "you counted the root: ..."}``.
    """
    if is_stub(value):
        return not_done(f"replace the {value!r} in {name} with your number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        return wrong(f"{name} should be a number, got {type(value).__name__}")
    if abs(number - float(expected)) <= rtol * max(abs(float(expected)), 1.0):
        return right(right_message, value)
    for slip, why in (mistakes or {}).items():
        if abs(number - float(slip)) <= rtol * max(abs(float(slip)), 1.0):
            return wrong(why)
    return wrong(hint)
