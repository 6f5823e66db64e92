# SPDX-License-Identifier: GPL-3.0-or-later
"""docs/operators.md is what ``tools/operators_doc.py`` generates from the code
(``make operators-doc`` rewrites it), and every link to it resolves."""

import os
import re

import pytest

bpy = pytest.importorskip("bpy")

import operators_doc  # noqa: E402  (tools/operators_doc.py)
import scenes  # noqa: E402

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def test_the_committed_reference_is_what_the_code_generates():
    with open(operators_doc.DOC, encoding="utf-8") as f:
        committed = f.read().splitlines()
    generated = operators_doc.generate().splitlines()
    first = next((i for i, (a, b) in enumerate(zip(committed, generated)) if a != b),
                 min(len(committed), len(generated)))
    assert committed == generated, (
        f"docs/operators.md differs from the code at line {first + 1}: run `make operators-doc`\n"
        f"  committed: {committed[first] if first < len(committed) else '(end of file)'}\n"
        f"  generated: {generated[first] if first < len(generated) else '(end of file)'}")


def test_every_operator_has_an_entry_and_every_link_to_one_resolves():
    with open(operators_doc.DOC, encoding="utf-8") as f:
        text = f.read()
    names = operators_doc.operator_names(bpy)
    assert len(names) >= 40
    anchors = {f"transient{n}" for n in names}
    assert {f"transient{h}" for h in re.findall(r"^## transient\.(\w+)$", text, re.M)} == anchors
    root = os.path.dirname(os.path.dirname(operators_doc.DOC))
    linked = set()
    for doc in ("README.md", "docs/manual.md"):
        with open(os.path.join(root, doc), encoding="utf-8") as f:
            links = re.findall(r"operators\.md#([\w-]+)", f.read())
        assert set(links) <= anchors, f"{doc} links to a missing entry: {set(links) - anchors}"
        linked |= set(links)
    assert linked, "the manual links its tools to the reference"
