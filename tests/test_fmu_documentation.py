"""Each FMU's ``documentation/index.html`` (FMI 2.0, section 2.3; FMI 3.0, section 2.5), in
both archives of each FMU (``dist/`` and ``dist/fmi3/``), read with parsers this project did
not write: html5lib (the HTML5 parsing algorithm, strict, so any parse error fails) for the
page and fmpy for the model description it must match. The two pages come from one text; each
speaks its version (type names, token, function names) and lists its version's variables.

A page with one broken end tag is shown to the same parser, so the validity check is known
to be able to fail.
"""

from __future__ import annotations

import re
import zipfile

import html5lib
import pytest
from fmpy import read_model_description

from servo_testkit import paths

ENTRY = "documentation/index.html"
XHTML = "{http://www.w3.org/1999/xhtml}"
#: An FMI function name of each version, as a page would spell it.
FUNCTION = {2: re.compile(r"\bfmi2[A-Z]\w*"), 3: re.compile(r"\bfmi3[A-Z]\w*")}


@pytest.fixture(params=[(v, n) for v in (2, 3) for n in paths.FMU_NAMES], ids=lambda p: f"fmi{p[0]}-{p[1]}")
def archive(request, fmu_dir):
    """(FMI version, path) of each archive: dist/NAME.fmu and dist/fmi3/NAME.fmu."""
    version, name = request.param
    path = (fmu_dir / "fmi3" if version == 3 else fmu_dir) / f"{name}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `servo-harness package` first", pytrace=False)
    return version, path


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


def test_the_page_is_valid_self_contained_html(archive):
    _, path = archive
    tree = parse_strict(page_of(path))
    title = tree.find(f"{XHTML}head/{XHTML}title")
    assert title is not None and title.text == read_model_description(str(path)).modelName
    for tag in ("script", "link", "img", "iframe", "object", "embed"):
        assert not list(tree.iter(f"{XHTML}{tag}")), f"the page has a <{tag}>"
    for element in tree.iter():
        for attribute in ("src", "href"):
            value = element.get(attribute)
            assert value is None or value.startswith("#"), f"<{element.tag} {attribute}={value!r}> leaves the page"


def test_the_strict_parser_refuses_a_broken_page(archive):
    broken = page_of(archive[1]).replace("</td>", "</tdd>", 1)
    with pytest.raises(html5lib.html5parser.ParseError):
        parse_strict(broken)


def test_every_variable_is_shown_as_fmpy_reads_it(archive):
    _, path = archive
    md = read_model_description(str(path))
    rows = variable_rows(parse_strict(page_of(path)))
    assert sorted(rows) == sorted(v.name for v in md.modelVariables)
    for v in md.modelVariables:
        row = rows[v.name]
        unit = v.unit or ""
        if v.displayUnit:
            unit += f", shown in {v.displayUnit}"
        assert row["unit"] == unit, v.name
        assert row["description"] == (v.description or ""), v.name
        assert row["kind"] == f"{v.causality} {v.variability}", v.name
        if v.dimensions:  # `Float64[4] of gamma1_hat, ...`
            size = "x".join(str(d.start) for d in v.dimensions)
            assert row["type"].startswith(f"{v.type}[{size}] of "), (v.name, row["type"])
        else:
            assert row["type"] == v.type, (v.name, row["type"])
        start = row["start"]
        if v.start is None:
            assert start == ("" if v.causality == "independent" else "calculated"), v.name
        elif v.type in ("Real", "Float64"):
            assert float(start.split(" ")[0]) == float(v.start), (v.name, start, v.start)
        else:  # Integer and Boolean, as the model description spells them ("true", "10000")
            assert start == str(v.start).lower(), (v.name, start, v.start)


def test_an_array_row_lists_its_elements(fmu_dir):
    path = fmu_dir / "fmi3" / "ServoIdentifier.fmu"
    md = read_model_description(str(path))
    rows = variable_rows(parse_strict(page_of(path)))
    arrays = [v for v in md.modelVariables if v.dimensions]
    assert {v.name for v in arrays} == {"theta_hat", "theta_ls"}
    assert rows["theta_hat"]["type"] == "Float64[4] of gamma1_hat, gamma2_hat, b_hat, d_hat"
    assert rows["theta_ls"]["type"] == "Float64[4] of gamma1_ls, gamma2_ls, b_ls, d_ls"


def test_each_page_speaks_its_version(archive):
    """No function name of the other version; the token under its version's name; the
    identifier's calling sequence in its version's calls."""
    version, path = archive
    page = page_of(path)
    other = FUNCTION[5 - version].findall(page)
    assert not other, f"the FMI {version}.0 page names {sorted(set(other))}"
    md = read_model_description(str(path))
    token = "instantiationToken" if version == 3 else "GUID"
    assert f'<th scope="row">{token}</th><td>{md.guid}</td>' in page
    assert f'<th scope="row">FMI version</th><td>{version}.0</td>' in page
    if md.modelName == "ServoIdentifier":
        own = {2: ["fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2DoStep", "fmi2SetReal", "fmi2Terminate"],
               3: ["fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode", "fmi3DoStep", "fmi3SetFloat64", "fmi3Terminate"]}
        assert set(own[version]) <= set(FUNCTION[version].findall(page)), FUNCTION[version].findall(page)


def test_angles_are_shown_in_degrees(archive):
    md = read_model_description(str(archive[1]))
    rad = next(u for u in md.unitDefinitions if u.name == "rad")
    assert [(d.name, d.factor) for d in rad.displayUnits] == [("deg", 57.29577951308232)]
    x = next(v for v in md.modelVariables if v.name == "x")
    assert x.displayUnit == "deg"
