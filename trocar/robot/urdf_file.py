"""Finding and reading a URDF: ``package://`` references, links removed, Pinocchio's parser.

``package://NAME/path`` references are resolved in the ``cmeel.prefix/share`` folder of the Python
environment (where ``example-robot-data`` installs its robots) and in ``ROS_PACKAGE_PATH``.
Visuals and collisions are dropped before parsing: meshes play no part in the dynamics.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from trocar.errors import RobotFileError

__all__ = ["read_urdf_model", "resolve_urdf_reference", "urdf_xml"]


def _package_roots() -> list[Path]:
    roots = []
    for entry in sys.path:
        p = Path(entry or ".") / "cmeel.prefix" / "share"
        if p.is_dir():
            roots.append(p)
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            roots.append(Path(entry))
    return roots


def resolve_urdf_reference(reference: str | Path, relative_to: Path | None = None) -> Path:
    """The file a URDF reference names: ``package://NAME/path`` (see the module docstring), an
    absolute path, or a path relative to ``relative_to`` (the robot file's folder)."""
    text = str(reference)
    if text.startswith("package://"):
        rest = text[len("package://") :]
        package, _, sub = rest.partition("/")
        tried = []
        for root in _package_roots():
            candidate = root / package / sub
            tried.append(str(candidate))
            if candidate.is_file():
                return candidate
        hint = (
            "install it with `pip install example-robot-data`"
            if package == "example-robot-data"
            else f"install the package that ships {package!r} or add its parent to ROS_PACKAGE_PATH"
        )
        raise RobotFileError(
            f"{text}: package {package!r} not found (looked in {tried or 'no package folder'}); "
            + hint
        )
    path = Path(text)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if not path.is_file():
        raise RobotFileError(f"{path}: no such URDF file")
    return path


def _parse(path: Path) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(f"{path}: not a valid URDF (XML error: {exc})") from exc
    except OSError as exc:
        raise RobotFileError(f"{path}: cannot read the URDF: {exc}") from exc
    if root.tag != "robot":
        raise RobotFileError(f"{path}: not a URDF: the root element is <{root.tag}>, not <robot>")
    return root


def _doomed(
    root: ET.Element, path: Path, remove_links: tuple[str, ...]
) -> tuple[list[str | None], set[str | None], list[ET.Element]]:
    """The links in ``remove_links`` and every link below them, and the joints that hold them."""
    links = [e.get("name") for e in root.findall("link")]
    joints = root.findall("joint")
    children: dict[str | None, list[tuple[ET.Element, str | None]]] = {}
    for j in joints:
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append((j, child.get("link")))
    doomed_links: set[str | None] = set()
    doomed_joints: list[ET.Element] = []
    for name in remove_links:
        if name not in links:
            raise RobotFileError(
                f"{path}: remove_links: no link {name!r} in the URDF; links: {links}"
            )
        stack: list[str | None] = [name]
        while stack:
            link = stack.pop()
            doomed_links.add(link)
            for j, child_link in children.get(link, []):
                doomed_joints.append(j)
                stack.append(child_link)
    for j in joints:
        child = j.find("child")
        if child is not None and child.get("link") in doomed_links and j not in doomed_joints:
            doomed_joints.append(j)
    return links, doomed_links, doomed_joints


def urdf_xml(path: Path, remove_links: tuple[str, ...]) -> tuple[str, list[str | None]]:
    """The URDF text without ``remove_links`` (and everything below them), without visuals and
    collisions (meshes play no part in the dynamics), and the names of its links."""
    root = _parse(path)
    links, doomed_links, doomed_joints = _doomed(root, path, remove_links)
    for e in list(root):
        if (e.tag == "link" and e.get("name") in doomed_links) or e in doomed_joints:
            root.remove(e)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    kept = [n for n in links if n not in doomed_links]
    return ET.tostring(root, encoding="unicode"), kept


def read_urdf_model(path: Path, remove_links: tuple[str, ...]) -> pin.Model:
    """The full Pinocchio model of the URDF at ``path`` less ``remove_links``; only joints with
    one coordinate per velocity (revolute, prismatic) are accepted."""
    xml, _ = urdf_xml(path, remove_links)
    try:
        full = pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotFileError(f"{path}: Pinocchio cannot read this URDF: {exc}") from exc
    if full.nq != full.nv:
        bad = [
            full.names[i] for i in range(1, full.njoints) if full.joints[i].nq != full.joints[i].nv
        ]
        raise RobotFileError(
            f"{path}: joint(s) {bad} have nq != nv (continuous or spherical); trocar takes revolute "
            "and prismatic joints with limits"
        )
    return full
