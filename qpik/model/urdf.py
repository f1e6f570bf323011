"""URDF files as the ROS world writes them, made ready for MuJoCo's importer.

Description packages name their meshes ``package://NAME/path`` (and sometimes
``file:///abs/path``); ROS finds package NAME as a folder named NAME on
``ROS_PACKAGE_PATH`` (often ``share/NAME``). MuJoCo reads such a name as a file name, cannot
read Collada (``.dae``) at all, strips the folders of every mesh path and fuses the links
on fixed joints into their parents. :func:`prepare_urdf` rewrites the file's text before
MuJoCo sees it:

* every mesh path resolved, in this order: the task's ``robot.packages`` mapping
  (NAME -> folder), the folders on ``ROS_PACKAGE_PATH`` (a folder NAME in one of them, its
  ``share/NAME``, or the entry itself when it is named NAME), then the folders above the
  URDF (a package's share layout: the URDF anywhere below ``share/NAME``);
* a visual mesh MuJoCo cannot read (or cannot find) is dropped, with one warning that
  counts them by format: kinematics and control need no visuals; a collision mesh it
  cannot read is dropped with a warning too (the ``collision:`` block then lacks that
  link's shape); a collision mesh that is not there is an error;
* ``<compiler strippath="false" fusestatic="false">``, so the resolved paths are used
  as they are and a link on a fixed joint (a flange, a tool frame) stays a body that a
  task can name as ``robot.frame.body``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

from qpik.errors import RobotModelError

__all__ = ["MESH_FORMATS", "find_package", "prepare_urdf", "resolve_uri"]

#: Mesh files MuJoCo reads.
MESH_FORMATS = (".stl", ".obj", ".msh")


def find_package(name: str, urdf: Path, packages: dict[str, Path] | None = None) -> Path | None:
    """The folder of ROS package ``name`` for the URDF at ``urdf`` (None: not found)."""
    if packages and name in packages:
        return Path(packages[name])
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if not entry:
            continue
        root = Path(entry)
        for candidate in (root / name, root / "share" / name):
            if candidate.is_dir():
                return candidate
        if root.name == name and root.is_dir():
            return root
    for parent in urdf.resolve().parents:  # a package's own layout around the URDF
        if parent.name == name:
            return parent
        if (parent / name).is_dir():
            return parent / name
        if (parent / "share" / name).is_dir():
            return parent / "share" / name
    return None


def resolve_uri(uri: str, urdf: Path, packages: dict[str, Path] | None = None) -> Path:
    """The file a URDF mesh ``filename`` names: ``package://NAME/rest``, ``file://PATH``,
    or a path relative to the URDF's folder.

    Raises:
        RobotModelError: A package that cannot be found (the message says where it looked).
    """
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        root = find_package(name, urdf, packages)
        if root is None:
            raise RobotModelError(
                f"{urdf.name}: mesh {uri!r}: no ROS package {name!r} in robot.packages, on "
                f"ROS_PACKAGE_PATH or above the URDF; map it: robot.packages: {{{name}: FOLDER}}"
            )
        return root / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    path = Path(uri)
    return path if path.is_absolute() else urdf.parent / path


def prepare_urdf(path: Path, packages: dict[str, Path] | None = None) -> tuple[str, list[str]]:
    """The URDF's text ready for MuJoCo (see the module docstring) and the warnings
    (one line each) about what was dropped.

    Raises:
        RobotModelError: The file does not parse, a package is not found, or a collision
            mesh is not where its URI says.
    """
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot load robot model {path}: {exc}") from None
    root = tree.getroot()
    dropped: Counter[str] = Counter()
    missing_visual = 0
    collision_dropped: Counter[str] = Counter()
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for element in list(link.findall(kind)):
                mesh = element.find("geometry/mesh")
                if mesh is None or mesh.get("filename") is None:
                    continue
                file = resolve_uri(mesh.get("filename", ""), path, packages)
                fmt = file.suffix.lower() or "(none)"
                readable = fmt in MESH_FORMATS
                if kind == "visual":
                    if not readable:
                        dropped[fmt] += 1
                    elif not file.is_file():
                        missing_visual += 1
                    else:
                        mesh.set("filename", str(file))
                        continue
                    link.remove(element)
                    continue
                if not readable:
                    collision_dropped[fmt] += 1
                    link.remove(element)
                    continue
                if not file.is_file():
                    raise RobotModelError(
                        f"{path.name}: link {link.get('name')!r}: collision mesh "
                        f"{mesh.get('filename')!r} is not at {file}"
                    )
                mesh.set("filename", str(file))
    _compiler(root)
    warnings = []
    if dropped or missing_visual:
        parts = [f"{n} {fmt}" for fmt, n in sorted(dropped.items())]
        if missing_visual:
            parts.append(f"{missing_visual} not found")
        warnings.append(
            f"{path.name}: dropped {sum(dropped.values()) + missing_visual} visual meshes MuJoCo "
            f"cannot read ({', '.join(parts)}); kinematics and control do not use them"
        )
    if collision_dropped:
        parts = [f"{n} {fmt}" for fmt, n in sorted(collision_dropped.items())]
        warnings.append(
            f"{path.name}: dropped {sum(collision_dropped.values())} collision meshes MuJoCo "
            f"cannot read ({', '.join(parts)}): a collision: block does not see those links"
        )
    return ET.tostring(root, encoding="unicode"), warnings


def _compiler(root: ET.Element) -> None:
    """``<mujoco><compiler strippath="false" fusestatic="false"/></mujoco>`` in the URDF
    (kept beside the file's own MuJoCo options, if it has any)."""
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    compiler.set("strippath", "false")
    compiler.set("fusestatic", "false")
