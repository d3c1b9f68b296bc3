"""Hostile corpus, XML side: every string that can reach a modelDescription, an SSD or an SSV.

XML 1.0 cannot hold most C0 control characters, U+FFFE and U+FFFF, escaped or not: a scenario
holding one in any field is refused at load, in one line naming the key (exit code 2, nothing
written); a plant description the same when it is built. Every other character is escaped by the
writers: the files written parse with two parsers (the standard library's and lxml's strict one)
and give the text back as written.
"""

import zipfile
from pathlib import Path

import pytest
from lxml import etree as lxml_etree

from pptc.cli import main
from pptc.master.xmltext import first_bad_string, xml_problem

pytestmark = pytest.mark.faults

BAD_CHARACTERS = ["\u0001", "\u0000", "\u0008", "\u000b", "\u000c", "\u001b", "\u001f", "\ufffe", "\uffff"]

BASE = {
    "name": '"xmlcase"',
    "description": '"a scenario"',
    "instance": "plant",
    "fmu": '"PptcPlantExample1"',
    "param": "iota",
    "value": "3.0",
    "order": '"gauss-seidel"',
    "record": '"plant.x1"',
    "label": '"loop"',
    "e1": '"plant.x1"',
}

TEMPLATE = """name = {name}
description = {description}

[experiment]
stop = 0.1
step = 0.01
order = {order}

[instances.{instance}]
fmu = {fmu}
parameters = {{ {param} = {value} }}

[output]
record = [{record}]

[[analysis]]
label = {label}
e1 = {e1}
"""


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string, every character that TOML needs escaped as \\uXXXX."""
    return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in text) + '"'


# field -> (what to change, the key the refusal names)
FIELDS = {
    "name": (lambda c: {"name": _toml_string(f"a{c}b")}, "name"),
    "description": (lambda c: {"description": _toml_string(f"text{c}more")}, "description"),
    "instance-name": (lambda c: {"instance": _toml_string(f"pl{c}ant")}, "instances.pl*"),
    "fmu-path": (lambda c: {"fmu": _toml_string(f"dir/pl{c}ant.fmu")}, "instances.plant.fmu"),
    "parameter-name": (lambda c: {"param": _toml_string(f"io{c}ta")}, "instances.plant.parameters.io*"),
    "string-value": (lambda c: {"param": "label", "value": _toml_string(f"v{c}")}, "instances.plant.parameters.label"),
    "order": (lambda c: {"order": _toml_string(f"gauss{c}seidel")}, "experiment.order"),
    "record": (lambda c: {"record": _toml_string(f"plant.x{c}1")}, "output.record[0]"),
    "label": (lambda c: {"label": _toml_string(f"lo{c}op")}, "analysis[0].label"),
    "signal": (lambda c: {"e1": _toml_string(f"plant.e{c}1")}, "analysis[0].e1"),
}


def _scenario(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(TEMPLATE.format(**{**BASE, **changes}), encoding="utf-8")
    return path


def _refused(capsys, argv, key: str, words=("XML 1.0",)) -> str:
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    wanted = f": {key[:-1]}" if key.endswith("*") else f": {key}: "      # *: the key itself, escaped, follows
    assert wanted in lines[0] and any(w in lines[0] for w in words), (key, lines[0])
    assert lines[0].isprintable(), lines[0]          # the character itself is not echoed raw
    return lines[0]


@pytest.mark.parametrize("field", sorted(FIELDS))
@pytest.mark.parametrize("command", ["run", "export-ssp", "export-container"])
def test_a_character_xml_cannot_hold_is_refused_field_by_field(tmp_path, capsys, monkeypatch, field, command):
    monkeypatch.chdir(tmp_path)
    change, key = FIELDS[field]
    for character in (BAD_CHARACTERS if command == "export-ssp" else BAD_CHARACTERS[:1]):
        path = _scenario(tmp_path, **change(character))
        target = tmp_path / ("x.ssp" if command == "export-ssp" else "x.fmu")
        argv = [command, str(path)] + (["--out", str(tmp_path / "run")] if command == "run" else ["-o", str(target)])
        line = _refused(capsys, argv, key)
        assert f"U+{ord(character):04X}" in line
        assert not target.exists() and not (tmp_path / "run").exists()


def test_the_walk_names_keys_and_nested_values():
    assert first_bad_string({"a": {"b": ["ok", "x\u0002"]}}) == ("a.b[1]", xml_problem("x\u0002"))
    assert first_bad_string({"a": {"k\u0003": 1}})[0] == "a.k\u0003"
    assert first_bad_string({"a": ["\t\n\r", "<&\"'>", "caf\u00e9 \u6f22 \u007f \U0001f600"]}) is None


HOLDABLE = "<tag> & \"double\" 'single' \t tab \n newline \r cr caf\u00e9 \u6f22\u5b57 \u007f \U0001f600 ]]> &amp;"


def _parse_both(data: bytes):
    """The document as the standard library and lxml (strict, no recovery) read it."""
    from xml.etree import ElementTree

    strict = lxml_etree.XMLParser(recover=False, resolve_entities=False)
    return ElementTree.fromstring(data), lxml_etree.fromstring(data, strict)


def test_text_xml_can_hold_is_written_and_read_back_in_the_ssd(tmp_path, capsys, built_fmus):
    path = _scenario(tmp_path, description=_toml_string(HOLDABLE))
    target = tmp_path / "x.ssp"
    assert main(["export-ssp", str(path), "-o", str(target), "--defaults", "generic"]) == 0, capsys.readouterr().err
    with zipfile.ZipFile(target) as z:
        data = z.read("SystemStructure.ssd")
    for root in _parse_both(data):
        system = next(e for e in root.iter() if str(e.tag).endswith("}System"))
        assert system.get("description") == HOLDABLE


def test_text_xml_can_hold_is_written_and_read_back_in_the_container(tmp_path, capsys, built_fmus):
    path = _scenario(tmp_path, description=_toml_string(HOLDABLE))
    target = tmp_path / "x.fmu"
    assert main(["export-container", str(path), "-o", str(target), "--defaults", "generic"]) == 0, \
        capsys.readouterr().err
    with zipfile.ZipFile(target) as z:
        data = z.read("modelDescription.xml")
    for root in _parse_both(data):
        assert root.get("description").startswith("<tag> & \"double\" 'single'")


PLANT = '''name = "XmlPlant"
description = {description}
f = ["0"]
[units]
x1 = {unit}
'''


@pytest.mark.parametrize("field, key", [("description", "description"), ("unit", "units.x1")])
def test_a_plant_description_with_such_a_character_is_refused_naming_the_key(tmp_path, capsys, field, key):
    values = {"description": '"a plant"', "unit": '"m"', field: _toml_string("a\u0001b")}
    path = tmp_path / "plant.toml"
    path.write_text(PLANT.format(**values), encoding="utf-8")
    _refused(capsys, ["build", "--plant", str(path), "--out", str(tmp_path / "fmus")], key,
             ("XML 1.0", "printable"))      # units: the plant's own rule (printable) holds first
    assert not list((tmp_path / "fmus").rglob("*.fmu")) if (tmp_path / "fmus").exists() else True


def test_a_plant_description_with_markup_builds_a_valid_model_description(tmp_path, capsys):
    from fmpy.validation import validate_fmu

    path = tmp_path / "plant.toml"
    path.write_text(PLANT.format(description=_toml_string("<b> & \"x\" 'y' caf\u00e9"), unit='"m"'),
                    encoding="utf-8")
    assert main(["build", "--plant", str(path), "--out", str(tmp_path / "fmus")]) == 0, capsys.readouterr().err
    (fmu,) = (tmp_path / "fmus").rglob("XmlPlant.fmu")
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:
        for root in _parse_both(z.read("modelDescription.xml")):
            assert root.get("description").startswith("<b> & \"x\" 'y' caf\u00e9")


def test_the_exporters_last_check_names_the_element_and_attribute():
    from xml.etree import ElementTree

    from pptc.errors import ConfigurationError
    from pptc.master.xmltext import check_tree

    root = ElementTree.Element("System", {"name": "loop"})
    ElementTree.SubElement(root, "Connector", {"name": "x1", "kind": "out\u0002put"})
    with pytest.raises(ConfigurationError, match=r"<Connector name='x1'> attribute kind: holds the character U\+0002"):
        check_tree(root, "SystemStructure.ssd")
    root[0].set("kind", "output")
    root[0].text = "\ufffe"
    with pytest.raises(ConfigurationError, match="text: holds the character U\\+FFFE"):
        check_tree(root, "SystemStructure.ssd")


@pytest.mark.parametrize("command, member", [("export-ssp", "SystemStructure.ssd"),
                                             ("export-container", "modelDescription.xml")])
def test_a_string_parameter_with_markup_is_read_back_as_written(tmp_path, capsys, third_party_fmus, command, member):
    label = "<a & \"b\"> 'c'\n\tz caf\u00e9"
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop = 0.1\nstep = 0.01\n[instances.t]\nfmu = "{third_party_fmus["types"]}"\n'
                    f'parameters = {{ label = {_toml_string(label)} }}\n', encoding="utf-8")
    target = tmp_path / ("x.ssp" if command == "export-ssp" else "x.fmu")
    assert main([command, str(path), "-o", str(target), "--defaults", "generic"]) == 0, capsys.readouterr().err
    with zipfile.ZipFile(target) as z:
        data = z.read(member)
    for root in _parse_both(data):
        found = [e.get("value") if e.get("value") is not None else e.get("start") for e in root.iter()
                 if label in (e.get("value"), e.get("start"))]
        assert found == [label], found
