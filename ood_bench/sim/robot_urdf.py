"""The robot's URDF as the simulator loads it: SIMPLER's file without the empty frames fixed to its fixed base.

SIMPLER's Google-robot URDF has 37 links; 15 of them (``link_base_inertial``, the IMU mounts and IMUs, eight
time-of-flight and two cliff sensor frames) have no inertial, no visual and no collision and hang by fixed joints
from ``link_base``, which is itself fixed to the world. They move nothing and nothing moves them, yet PhysX steps
each as a link of the articulation, 25 solver iterations a substep. ``simulated_urdf`` writes a copy without them
(every other element as it is, mesh paths made absolute) once, into the prepared asset cache, and the agent loads
that. A frame that carries something, or that hangs from a link that moves (the camera mount, the TCP), stays.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

from ..benchmark import paths


def _root_link(robot: ET.Element) -> str:
    children = {joint.find("child").get("link") for joint in robot.iter("joint")}
    (root,) = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
    return root


def empty_fixed_frames(robot: ET.Element) -> set[str]:
    """Links with nothing in them whose joints up to the fixed root link are all fixed, and under which hang only
    such links (the frames that can be removed without changing any body the engine simulates)."""
    empty = {link.get("name") for link in robot.findall("link") if len(link) == 0}
    fixed_children: dict[str, list[str]] = {}
    other_children: set[str] = set()
    for joint in robot.iter("joint"):
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        if joint.get("type") == "fixed":
            fixed_children.setdefault(parent, []).append(child)
        else:
            other_children.add(parent)

    def removable(name: str) -> bool:
        return name in empty and name not in other_children and all(map(removable, fixed_children.get(name, [])))

    out: set[str] = set()
    stack = [_root_link(robot)]  # the agent fixes the root link to the world
    while stack:
        for child in fixed_children.get(stack.pop(), []):
            if removable(child):
                out.update(_subtree_links(child, fixed_children))
            else:
                stack.append(child)  # it carries something and is fixed to the base: look below it
    return out


def _subtree_links(name: str, fixed_children: dict) -> list[str]:
    return [name] + [n for c in fixed_children.get(name, []) for n in _subtree_links(c, fixed_children)]


def stripped_urdf_text(source: Path) -> str:
    """``source`` without its empty fixed frames, mesh file names made absolute."""
    tree = ET.parse(source)
    robot = tree.getroot()
    removed = empty_fixed_frames(robot)
    for element in list(robot):
        if element.tag == "link" and element.get("name") in removed:
            robot.remove(element)
        elif element.tag == "joint" and element.find("child").get("link") in removed:
            robot.remove(element)
    for mesh in robot.iter("mesh"):
        filename = mesh.get("filename")
        if filename and not os.path.isabs(filename) and "://" not in filename:
            mesh.set("filename", str((source.parent / filename).resolve()))
    return ET.tostring(robot, encoding="unicode")


@lru_cache(maxsize=None)
def simulated_urdf(source: Path) -> Path:
    """The stripped copy of ``source`` in the prepared cache, written (atomically) when missing or different."""
    text = stripped_urdf_text(source)
    dest = paths.prepared_dir() / "robot" / f"{source.stem}.simulated.urdf"
    if not dest.is_file() or dest.read_text() != text:
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=dest.name + ".")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, dest)
    return dest
