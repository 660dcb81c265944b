"""Safe URDF loading into Pinocchio.

The XML is read and checked by the standard library before Pinocchio sees it:
document type declarations (and with them every internal or external entity) are refused,
so no URDF can make the parser read a local file or expand an entity bomb. Pinocchio then
parses the same string, never the path, so it reads nothing the check did not see.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pinocchio as pin

from ..exceptions import MimicJointError, URDFError


def read_urdf(path: str | os.PathLike[str], mimic: str = "reject") -> str:
    """Read a URDF file and return its text, checked for well-formedness and safety.

    Raises:
        URDFError: The file is missing, unreadable, not UTF-8, malformed XML, has a DOCTYPE
            (entities are refused), or has no ``<robot>`` root.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise URDFError(f"URDF file not found: '{p}'", str(p)) from None
    except IsADirectoryError:
        raise URDFError(f"URDF path is a directory, not a file: '{p}'", str(p)) from None
    except PermissionError:
        raise URDFError(f"URDF file is not readable (permission denied): '{p}'", str(p)) from None
    except UnicodeDecodeError as exc:
        raise URDFError(f"URDF file is not UTF-8 text: '{p}' ({exc.reason})", str(p)) from None
    except OSError as exc:
        raise URDFError(f"cannot read URDF file '{p}': {exc.strerror}", str(p)) from None
    check_urdf_xml(text, str(p), mimic)
    return text


def check_urdf_xml(text: str, path: str | None = None, mimic: str = "reject") -> ET.Element:
    """Parse URDF text with the standard library and refuse unsafe or malformed input.

    Args:
        mimic: ``"reject"`` (default) raises MimicJointError on ``<mimic>`` tags;
            ``"independent"`` accepts them, and each mimic joint is then an independent
            degree of freedom (Pinocchio's default reading), with exact dynamics.
    """
    where = f"'{path}'" if path else "URDF string"
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise URDFError(
            f"{where}: document type declarations and entities are not allowed in a URDF",
            path,
        )
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{where} is not well-formed XML: {exc}", path) from None
    if root.tag != "robot":
        raise URDFError(f"{where}: the root element is <{root.tag}>, expected <robot>", path)
    if mimic not in ("reject", "independent"):
        raise URDFError(f"mimic must be 'reject' or 'independent', got {mimic!r}", path)
    mimics = [j.get("name", "?") for j in root.iter("joint") if j.find("mimic") is not None]
    if mimics and mimic == "reject":
        raise MimicJointError(mimics)
    return root


def build_model(
    text: str, path: str | None = None, *, free_flyer: bool = False, mimic: str = "reject"
) -> pin.Model:
    """Build a Pinocchio model from checked URDF text; Pinocchio's errors become URDFError.

    Args:
        text: URDF XML, as returned by :func:`read_urdf`.
        path: The file it came from, for messages.
        free_flyer: Attach the root link to the world with a free-flyer joint named
            ``root_joint`` (nq = 7, nv = 6).
        mimic: See :func:`check_urdf_xml`.
    """
    check_urdf_xml(text, path, mimic)
    where = f"'{path}'" if path else "URDF string"
    captured: list[str] = []
    try:
        with _capture_stderr(captured):
            if free_flyer:
                model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer(), "root_joint")
            else:
                model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError, IndexError) as exc:
        # urdfdom explains itself on the C stderr ("Error:   child link [b] ... not found");
        # its first such line says more than Pinocchio's generic exception.
        reasons = [ln.split("Error:", 1)[1].strip() for ln in captured if "Error:" in ln]
        detail = reasons[0] if reasons else (str(exc).strip().splitlines() or [""])[0]
        raise URDFError(f"Pinocchio rejected {where}: {detail}", path) from None
    if model.nv == 0:
        raise URDFError(f"{where} has no moving joint", path)
    return model


@contextlib.contextmanager
def _capture_stderr(lines: list[str]) -> Iterator[None]:
    """Redirect the process-level stderr (fd 2) to a buffer, so C++ messages are kept."""
    try:
        fd = os.dup(2)
    except OSError:  # no fd 2 (embedded interpreters): capture nothing
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(fd, 2)
            os.close(fd)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def suggest_unactuated(text: str, path: str | None = None) -> list[str]:
    """Joints a URDF marks as unactuated.

    With ``<transmission>`` elements: the moving joints that no transmission drives.
    Without: the moving joints whose ``<limit effort="0">``.

    Raises:
        URDFError: No joint qualifies (then ``unactuated`` must be given by name).
    """
    root = check_urdf_xml(text, path)
    moving = [
        j.get("name", "")
        for j in root.iter("joint")
        if j.get("type") in ("revolute", "continuous", "prismatic", "floating", "planar")
    ]
    transmissions = root.findall("transmission")
    if transmissions:
        driven = {j.get("name") for t in transmissions for j in t.iter("joint")}
        picked = [n for n in moving if n not in driven]
        rule = "joints without a transmission"
    else:
        picked = []
        for j in root.iter("joint"):
            limit = j.find("limit")
            if j.get("name") in moving and limit is not None:
                try:
                    if float(limit.get("effort", "nan")) == 0.0:
                        picked.append(j.get("name", ""))
                except ValueError:
                    pass
        rule = 'joints with effort="0"'
    if not picked:
        where = f"'{path}'" if path else "the URDF"
        raise URDFError(
            f"cannot infer the unactuated joints of {where}: it has no {rule}; "
            "name them with unactuated=[...]",
            path,
        )
    return picked
