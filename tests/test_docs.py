"""docs/ERRATA.md: every item links a test that exists, and the README points to the file."""

from __future__ import annotations

import ast
import re
from pathlib import Path

# [`tests/x.py::test_y`](../tests/x.py) and the short form [`::test_z`](../tests/x.py)
_LINK = re.compile(r"\[`(?P<label>[^`]*)`\]\(\.\./(?P<path>tests/[^)]+)\)")


def _test_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}


def test_every_errata_item_links_existing_tests(repo_root: Path) -> None:
    text = (repo_root / "docs" / "ERRATA.md").read_text(encoding="utf-8")
    items = [
        block for block in re.split(r"\n(?=\d+\. |- \*\*)", text)
        if re.match(r"(\d+\. |- \*\*)", block)
    ]
    assert len(items) >= 15, f"expected the 6 misprints and 9 gaps, found {len(items)} items"
    for item in items:
        links = list(_LINK.finditer(item))
        assert "**Test**" in item and links, f"an item without a linked test:\n{item}"
        for link in links:
            path = repo_root / link["path"]
            assert path.is_file(), f"{link['path']} does not exist (linked from:\n{item})"
            if "::" in link["label"]:
                name = link["label"].split("::", 1)[1]
                assert name in _test_names(path), f"{link['path']} has no test {name}"


def test_readme_and_code_cite_the_errata_in_the_repository(repo_root: Path) -> None:
    readme = (repo_root / "README.md").read_text(encoding="utf-8")
    assert "(docs/ERRATA.md)" in readme, "the README's errata table does not link docs/ERRATA.md"
    for source in sorted((repo_root / "pinhop").rglob("*.py")):
        for match in re.finditer(r"\S*ERRATA\.md", source.read_text(encoding="utf-8")):
            assert match.group().lstrip("(`").startswith("docs/ERRATA.md"), (
                f"{source.relative_to(repo_root)} cites {match.group()!r}, not docs/ERRATA.md"
            )


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_examples_run(repo_root: Path, capsys) -> None:
    """The README's API examples run as printed, against the flat ``pinhop`` surface."""
    blocks = _python_blocks((repo_root / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 2, "the README lost its API examples"
    for block in blocks[:2]:
        assert "pinhop." in block
        namespace: dict[str, object] = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    printed = capsys.readouterr().out
    assert "0.2" in printed, printed
