"""Text that XML 1.0 can hold: the one rule for every string pptc writes into a modelDescription,
an SSD or its parameter values (SSV).

XML 1.0 has no way to write the C0 control characters other than tab, newline and carriage return
(U+0000..U+0008, U+000B, U+000C, U+000E..U+001F), nor U+FFFE, U+FFFF and lone surrogates: escaped
as ``&#1;`` they are still not well-formed, so no conforming parser reads a file that holds one.
pptc refuses them where they enter - a scenario at load (:func:`first_bad_string`, every key and
string value, naming the key), a plant description when it is built - rather than dropping or
replacing characters of the user's text unasked; the exporters check their whole tree again before
writing it (:func:`check_tree`). Everything else (``<``, ``&``, quotes, newlines, any other Unicode)
is escaped by the XML writer and read back as written.
"""

from __future__ import annotations

import re

from ..errors import ConfigurationError

__all__ = ["NOT_IN_XML", "xml_problem", "first_bad_string", "check_tree"]

NOT_IN_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff\ud800-\udfff]")
"""The characters XML 1.0 cannot hold, escaped or not."""


def xml_problem(text: str) -> str | None:
    """Why XML 1.0 cannot hold ``text`` ("holds the character U+0001 at position 3 ..."), or None."""
    bad = NOT_IN_XML.search(text)
    if bad is None:
        return None
    return (f"holds the character U+{ord(bad.group()):04X} at position {bad.start()}, which XML 1.0 (a "
            f"modelDescription, an SSD, an SSV) cannot hold, escaped or not")


def first_bad_string(data, where: str = "") -> tuple[str, str] | None:
    """``(key path, problem)`` of the first key or string in ``data`` (nested dicts and lists, as
    read from TOML) that XML 1.0 cannot hold, or None. Paths as the scenario's errors write them:
    ``instances.plant.parameters.name``, ``connections[2].to``."""
    if isinstance(data, str):
        problem = xml_problem(data)
        return None if problem is None else (where, problem)
    if isinstance(data, dict):
        for key, value in data.items():
            path = f"{where}.{key}" if where else str(key)
            problem = xml_problem(str(key))
            if problem is not None:
                return path, f"the key {problem}"
            found = first_bad_string(value, path)
            if found is not None:
                return found
    elif isinstance(data, (list, tuple)):
        for i, value in enumerate(data):
            found = first_bad_string(value, f"{where}[{i}]")
            if found is not None:
                return found
    return None


def check_tree(root, what: str) -> None:
    """Every tag, attribute and text of the ElementTree ``root`` holdable by XML 1.0.

    Raises
    ------
    pptc.errors.ConfigurationError
        Naming ``what`` (the file) and the element and attribute at fault.
    """
    for element in root.iter():
        tag = str(element.tag).rpartition("}")[2]
        name = element.get("name")
        place = f"{what}: <{tag}{f' name={name!r}' if name and xml_problem(name) is None else ''}>"
        for key, value in element.attrib.items():
            problem = xml_problem(str(value)) or xml_problem(str(key))
            if problem is not None:
                raise ConfigurationError(f"{place} attribute {key}: {problem}")
        for part, text in (("text", element.text), ("tail", element.tail)):
            if text and xml_problem(text) is not None:
                raise ConfigurationError(f"{place} {part}: {xml_problem(text)}")
