"""Each FMU's ``documentation/index.html`` (FMI 2.0, section 2.3), read with parsers this
project did not write: html5lib (the HTML5 parsing algorithm, strict, so any parse error
fails) for the page and fmpy for the model description it must match.

A page with one broken end tag is shown to the same parser, so the validity check is known
to be able to fail.
"""

from __future__ import annotations

import zipfile

import html5lib
import pytest
from fmpy import read_model_description

ENTRY = "documentation/index.html"
XHTML = "{http://www.w3.org/1999/xhtml}"


def page_of(fmu_path) -> str:
    with zipfile.ZipFile(fmu_path) as z:
        assert ENTRY in z.namelist(), f"{fmu_path.name} has no {ENTRY}"
        return z.read(ENTRY).decode("utf-8")


def parse_strict(text: str):
    return html5lib.HTMLParser(strict=True, namespaceHTMLElements=True).parse(text)


def text_of(element) -> str:
    return "".join(element.itertext())


def variable_rows(tree) -> dict[str, dict[str, str]]:
    """{variable name: {cell class: cell text}} from the rows with id="var-NAME"."""
    rows = {}
    for tr in tree.iter(f"{XHTML}tr"):
        row_id = tr.get("id", "")
        if row_id.startswith("var-"):
            assert row_id[4:] not in rows, f"two rows for {row_id}"
            rows[row_id[4:]] = {td.get("class"): text_of(td) for td in tr.iter(f"{XHTML}td")}
    return rows


def test_the_page_is_valid_self_contained_html(each_fmu):
    tree = parse_strict(page_of(each_fmu.path))
    title = tree.find(f"{XHTML}head/{XHTML}title")
    assert title is not None and title.text == each_fmu.model_description.modelName
    for tag in ("script", "link", "img", "iframe", "object", "embed"):
        assert not list(tree.iter(f"{XHTML}{tag}")), f"the page has a <{tag}>"
    for element in tree.iter():
        for attribute in ("src", "href"):
            value = element.get(attribute)
            assert value is None or value.startswith("#"), f"<{element.tag} {attribute}={value!r}> leaves the page"


def test_the_strict_parser_refuses_a_broken_page(each_fmu):
    broken = page_of(each_fmu.path).replace("</td>", "</tdd>", 1)
    with pytest.raises(html5lib.html5parser.ParseError):
        parse_strict(broken)


def test_every_variable_is_shown_as_fmpy_reads_it(each_fmu):
    md = read_model_description(str(each_fmu.path))
    rows = variable_rows(parse_strict(page_of(each_fmu.path)))
    assert sorted(rows) == sorted(v.name for v in md.modelVariables)
    for v in md.modelVariables:
        row = rows[v.name]
        unit = v.unit or ""
        if v.displayUnit:
            unit += f", shown in {v.displayUnit}"
        assert row["unit"] == unit, v.name
        assert row["description"] == (v.description or ""), v.name
        assert row["kind"] == f"{v.causality} {v.variability}", v.name
        start = row["start"]
        if v.start is None:
            assert start == "calculated", v.name
        elif v.type == "Real":
            assert float(start.split(" ")[0]) == float(v.start), (v.name, start, v.start)
        else:  # Integer and Boolean, as the model description spells them ("true", "10000")
            assert start == str(v.start).lower(), (v.name, start, v.start)


def test_angles_are_shown_in_degrees(each_fmu):
    md = read_model_description(str(each_fmu.path))
    rad = next(u for u in md.unitDefinitions if u.name == "rad")
    assert [(d.name, d.factor) for d in rad.displayUnits] == [("deg", 57.29577951308232)]
    assert md.modelVariables[0].name == "x" and md.modelVariables[0].displayUnit == "deg"
