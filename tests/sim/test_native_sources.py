"""The compiled code's sources stay small: files of one concept, short functions.

The house rule (no file in pinhop/ over ~500 lines, no function over ~80) holds for the
C++ too: every ``.cpp`` and ``.h`` under pinhop/ is measured here, its functions found by a
brace scan (a body opened on a line whose code has a ``)`` before the ``{``, outside
structs and namespaces; comments and string literals ignored).
"""

from __future__ import annotations

import re
from pathlib import Path

import pinhop

PACKAGE = Path(pinhop.__file__).parent
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80


def _sources() -> list[Path]:
    return sorted([*PACKAGE.rglob("*.cpp"), *PACKAGE.rglob("*.h")])


def function_lengths(text: str) -> list[tuple[int, str]]:
    """(lines, signature line) of every function body in C++ ``text`` (member or free)."""
    found = []
    body: tuple[int, int, str] | None = None  # (depth outside it, first line, signature)
    depth = 0
    for number, line in enumerate(text.splitlines()):
        code = re.sub(r'"(?:[^"\\]|\\.)*"', '""', line.split("//")[0])
        is_function = bool(re.search(r"\)\s*(?:const\s*)?(?::.*)?\{", code)) and not re.match(
            r"\s*(?:struct|class|namespace|extern)\b", code
        )
        for char in code:
            if char == "{":
                if is_function and body is None:
                    body = (depth, number, code.strip())
                depth += 1
            elif char == "}":
                depth -= 1
                if body is not None and body[0] == depth:
                    found.append((number - body[1] + 1, body[2]))
                    body = None
    return found


def test_the_scan_finds_functions_and_their_lengths():
    text = (
        "struct A {\n  int f(int x) const {\n    return x;  // }\n  }\n};\n"
        'void g() {\n  if (1) {\n    puts("}");\n  }\n}\n'
    )
    assert sorted(function_lengths(text)) == [(3, "int f(int x) const {"), (5, "void g() {")]


def test_no_source_file_or_function_is_long():
    sources = _sources()
    assert any(p.parent.name == "src" for p in sources)  # the simulator's src/ at least
    longest = 0
    for path in sources:
        text = path.read_text()
        name = path.relative_to(PACKAGE)
        assert len(text.splitlines()) <= MAX_FILE_LINES, f"{name}: {len(text.splitlines())} lines"
        for lines, signature in function_lengths(text):
            assert lines <= MAX_FUNCTION_LINES, f"{name}: {signature} is {lines} lines"
            longest = max(longest, lines)
    assert longest > 20  # the scan saw the step's real functions


def test_the_simulator_library_is_one_translation_unit():
    # api.cpp includes every part (a part it does not reach would not be compiled); a second
    # .cpp would compile Pinocchio's templates again and lose the inlining across the parts
    src = PACKAGE / "sim" / "native" / "src"
    assert [p.name for p in src.glob("*.cpp")] == ["api.cpp"]
    reached, todo = set(), ["api.cpp"]
    while todo:
        for name in re.findall(r'#include "(\w+\.h)"', (src / todo.pop()).read_text()):
            if name not in reached and (src / name).is_file():
                reached.add(name)
                todo.append(name)
    parts = {p.name for p in src.glob("*.h")}
    assert parts == reached, parts ^ reached
    assert not (PACKAGE / "sim" / "native" / "fastloop.cpp").exists()
