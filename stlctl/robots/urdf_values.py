"""Numbers in a URDF, read as PyBullet reads them, and checked where PyBullet cannot take them.

PyBullet's URDF parser reads every number with C's ``atof``: the longest number at the start of the
text, whatever follows (pybullet_data's ``biped/biped2d_pybullet.urdf`` has ``lower="-1.57."``, which
PyBullet simulates as -1.57). The torch kinematics must see the same values as the simulator, so
:func:`atof` reads such a number the same way; a text that does not start with a number (PyBullet
would read 0) is an error, as is a NaN or infinity where it would break the simulation.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

_LEADING_NUMBER = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


class UrdfError(ValueError):
    """The URDF cannot be read or modelled; the caller adds the descriptor file and key."""


def read_xml(path: Path) -> ET.Element:
    """The root element of the URDF at ``path``, read as PyBullet's tinyxml2 reads it: up to a NUL,
    blank lines before ``<?xml`` allowed (pybullet_data has both), and bytes that are not UTF-8 (a
    Latin-1 comment in a hand-written file: expat stopped at "not well-formed (invalid token)") taken
    as Latin-1, as :func:`pybullet_name` reads the names PyBullet returns."""
    try:
        data = Path(path).read_bytes().split(b"\0", 1)[0]
        data = data.lstrip() if data.lstrip().startswith(b"<?xml") else data
        try:
            return ET.fromstring(data)
        except ET.ParseError:
            try:
                data.decode("utf-8")
            except UnicodeDecodeError:
                return ET.fromstring(data.decode("latin-1").encode("utf-8"))
            raise
    except (OSError, ET.ParseError) as exc:
        raise UrdfError(f"cannot read URDF {path}: {exc}") from None


def pybullet_name(raw: bytes) -> str:
    """A joint or link name as PyBullet returns it (the file's bytes): UTF-8, else Latin-1 (see read_xml)."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def atof(text: str) -> float:
    """``text`` as PyBullet reads it: a number, or the number it starts with; ValueError otherwise."""
    try:
        return float(text)
    except ValueError:
        match = _LEADING_NUMBER.match(text)
        if match is None:
            raise
        return float(match.group())


def floats(text: str | None, default: str, n: int, where: str) -> np.ndarray:
    """``n`` finite numbers separated by blanks (``default`` when the attribute is absent); PyBullet reads
    the first ``n`` of more (pybullet_data's microtaur.urdf has ``rpy="-3.14159 1.57079 0 0"``), so do we."""
    try:
        vals = np.array([atof(v) for v in (text if text is not None else default).split()[:n]])
    except ValueError:
        xacro = text is not None and ("$(" in text or "${" in text)  # pybullet_data's husky.urdf has $(optenv ...)
        raise UrdfError(f"{where}: expected {n} numbers, got {text!r}"
                        + (" (a xacro expression: expand the file with xacro first)" if xacro else "")) from None
    if vals.shape != (n,) or not np.all(np.isfinite(vals)):
        raise UrdfError(f"{where}: expected {n} finite numbers, got {text!r}")
    return vals


def number(el: ET.Element | None, attr: str, default: float, joint: str) -> float:
    """A joint's ``<limit>`` / ``<dynamics>`` attribute (``default`` when the element or attribute is absent)."""
    if el is None or el.get(attr) is None:
        return default
    try:
        value = atof(el.get(attr, ""))
    except ValueError:
        value = math.nan
    if math.isnan(value):
        raise UrdfError(f"joint {joint!r}: <{el.tag} {attr}=...> is not a number: {el.get(attr)!r}") from None
    return value


def check_inertial(link: ET.Element) -> None:
    """Mass and inertia as PyBullet needs them: a NaN or infinite one made every state NaN from the
    first step, a negative mass a SystemError inside PyBullet's inverse dynamics."""
    name, inertial = link.get("name", "?"), link.find("inertial")
    mass = inertial.find("mass") if inertial is not None else None
    if mass is not None and not float(floats(mass.get("value"), "0", 1, f"link {name!r} mass")[0]) >= 0:
        raise UrdfError(f"link {name!r}: <mass value=...> must be >= 0, got {mass.get('value')!r}")
    inertia = inertial.find("inertia") if inertial is not None else None
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        if inertia is not None and inertia.get(key) is not None:
            floats(inertia.get(key), "0", 1, f"link {name!r} inertia {key}")
