"""The notebooks as a course: student copies made from the solutions, exercises that
report honestly in both, and every number a markdown cell states printed by a cell."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest

from actionkit import notebooks as nbtools

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = sorted((ROOT / "notebooks" / "solutions").glob("*.ipynb"))
STUDENTS = sorted((ROOT / "notebooks").glob("*.ipynb"))
BOTH = SOLUTIONS + STUDENTS
CHECK_CALL = re.compile(r"\bexercises\.check_\w+\(")
ids = [p.relative_to(ROOT / "notebooks").as_posix() for p in BOTH]


def read(path):
    return nbformat.read(path, as_version=4)


def text_outputs(cell) -> str:
    parts = []
    for out in cell.get("outputs", []):
        if out.get("output_type") == "stream":
            parts.append(out.get("text", ""))
        elif "data" in out:
            parts.append(out["data"].get("text/plain", ""))
        elif out.get("output_type") == "error":
            parts.append("\n".join(out.get("traceback", [])))
    return "".join(parts)


# --- the two copies ----------------------------------------------------------------------


def test_every_solution_notebook_has_a_student_copy_and_back():
    assert SOLUTIONS, "no notebooks/solutions/*.ipynb"
    assert [p.name for p in SOLUTIONS] == [p.name for p in STUDENTS]


@pytest.mark.parametrize("solution", SOLUTIONS, ids=[p.name for p in SOLUTIONS])
def test_student_copy_is_made_from_the_solutions(solution):
    want = nbtools.student_copy(read(solution), solution.name)
    have = read(ROOT / "notebooks" / solution.name)
    assert [(c.cell_type, c.source) for c in have.cells] == [
        (c.cell_type, c.source) for c in want.cells
    ], "stale student copy: run `python3 tasks.py notebooks --execute`"


@pytest.mark.parametrize("student", STUDENTS, ids=[p.name for p in STUDENTS])
def test_student_copy_holds_no_solution(student):
    nb = read(student)
    for i, cell in enumerate(nb.cells):
        for marker in (nbtools.BEGIN, nbtools.END, nbtools.STUB, "BEGIN SOLUTION"):
            assert marker not in cell.source, f"cell {i} still has {marker!r}"


@pytest.mark.parametrize("solution", SOLUTIONS, ids=[p.name for p in SOLUTIONS])
def test_every_exercise_has_a_solution_block(solution):
    nb = read(solution)
    checks = [c for c in nb.cells if c.cell_type == "code" and CHECK_CALL.search(c.source)]
    assert checks, "a chapter without exercises"
    for cell in checks:
        assert nbtools.BEGIN in cell.source or any(
            nbtools.BEGIN in c.source for c in nb.cells[: nb.cells.index(cell)]
        ), f"check without a solution before it: {cell.source[:80]!r}"


# --- checks report honestly in both copies ---------------------------------------------------


@pytest.mark.parametrize("path", BOTH, ids=ids)
def test_checks_pass_with_solutions_and_say_not_done_on_stubs(path):
    student = path.parent.name != "solutions"
    nb = read(path)
    cells = [c for c in nb.cells if c.cell_type == "code" and CHECK_CALL.search(c.source)]
    for cell in cells:
        out = text_outputs(cell)
        verdicts = re.findall(r"^(right|not done yet|not right yet): ", out, re.M)
        assert verdicts, f"a check that printed no verdict: {cell.source[:80]!r}\n{out}"
        if student:
            assert set(verdicts) == {"not done yet"}, f"a stub that passed or failed: {out}"
        else:
            assert set(verdicts) == {"right"}, f"a solution that does not pass: {out}"
        assert "Traceback" not in out


# --- numbers in the text come from the code ---------------------------------------------------

# numbers a markdown cell may state without printing them: definitions, not measurements
CONSTANTS = {
    "24", "23", "22", "52", "72", "207", "216", "459", "6,890", "6890", "31", "15", "30", "45",
    "16", "100", "120", "1,000",
}  # fmt: skip
NUMBER = re.compile(r"(?<![\w.\-])(\d{1,3}(?:,\d{3})+|\d+)(\.\d+)?(?:e[-+]?\d+)?(?![\w])")


def stated_numbers(markdown: str) -> list[str]:
    """Numbers in prose: not in code blocks, LaTeX, links, heading numbers, years or chapters."""
    text = re.sub(r"```.*?```", " ", markdown, flags=re.S)
    text = re.sub(r"\$\$.*?\$\$|\$[^$\n]+\$", " ", text, flags=re.S)
    text = re.sub(r"\]\([^)]*\)", "]", text)  # link targets
    text = re.sub(r"^#+\s*\d+\s*·", "#", text, flags=re.M)  # "## 3 · ..." section numbers
    text = re.sub(r"\b(?:19|20)\d\d\b", " ", text)  # years of papers
    text = re.sub(
        r"\b(?:chapter|chapters|notebook|notebooks|Exercise|Eq\.|Table|S)\s*\d+(?:\s*[-–]\s*\d+)?",
        " ",
        text,
        flags=re.I,
    )  # noqa: E501
    text = re.sub(r"\b\d\d_\w+", " ", text)  # notebook file names
    found = []
    for m in NUMBER.finditer(text):
        token = m.group(0)
        if token in CONSTANTS:
            continue
        if "." not in token and "e" not in token and int(token.replace(",", "")) <= 12:
            continue  # small counts and ordinals ("two rows", "step 3")
        found.append(token)
    return found


def _normal(token: str) -> str:
    return token.replace(",", "")


@pytest.mark.parametrize("path", BOTH, ids=ids)
def test_every_measured_number_in_the_text_is_printed(path):
    nb = read(path)
    outputs = " ".join(_normal(text_outputs(c)) for c in nb.cells if c.cell_type == "code")
    missing = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "markdown":
            continue
        for token in stated_numbers(cell.source):
            if not re.search(rf"(?<![\d.]){re.escape(_normal(token))}(?![\d])", outputs):
                missing.append(f"cell {i}: {token}")
    assert not missing, "numbers stated in markdown but printed by no cell: " + ", ".join(missing)


# --- the stripping itself -----------------------------------------------------------------------


def test_strip_code_replaces_blocks_with_stubs():
    src = (
        "def f(x):\n"
        "    ### BEGIN SOLUTION\n"
        "    return 2 * x\n"
        "    ### END SOLUTION\n"
        "### BEGIN SOLUTION\n"
        "### STUB: answer = None  # your number\n"
        "answer = 459\n"
        "### END SOLUTION\n"
        "check(answer)"
    )
    assert nbtools.strip_code(src) == (
        "def f(x):\n"
        '    raise NotImplementedError("your code here")\n'
        "answer = None  # your number\n"
        "check(answer)"
    )


@pytest.mark.parametrize(
    "src, fragment",
    [
        ("### BEGIN SOLUTION\nx = 1", "never closed"),
        ("x = 1\n### END SOLUTION", "without"),
        ("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION", "inside another"),
    ],
)
def test_unbalanced_markers_are_refused(src, fragment):
    with pytest.raises(nbtools.SolutionMarkerError, match=fragment):
        nbtools.strip_code(src, "nb cell 3")


def test_markdown_solutions_and_solution_only_cells_are_removed():
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell(
            "Q?\n<!-- BEGIN SOLUTION -->\nA: 42\n<!-- END SOLUTION -->\n"
        ),
        nbformat.v4.new_code_cell("print('instructor')", metadata={"tags": ["solution-only"]}),
        nbformat.v4.new_code_cell("x = 1"),
    ]
    copy = nbtools.student_copy(nb, "x.ipynb")
    assert [c.source for c in copy.cells] == ["Q?\n", "x = 1"]
    assert copy.metadata["actionkit"]["copy"] == "student"


def test_stated_numbers_skips_constants_years_and_sections():
    md = (
        "## 3 · Shapes\nLoper et al. (2015) use 24 joints and 207 features; chapter 01 builds "
        "6,892 vertices in about 20 s, error 3.5 mm, $10^{-4}$, `x = 0.1`."
    )
    assert stated_numbers(md) == ["6,892", "20", "3.5", "0.1"]
