"""The robot's URDF for `robot_description`: the config's URDF file as it is, or the inline
`model.links` tree written out as URDF (links with their inertia, joints with origin, axis and
limits)."""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

from robotd.config.schema import LinkSpec, ModelSpec


def _v(xs) -> str:
    return " ".join(f"{float(x):.9g}" for x in xs)


def _link(link: LinkSpec) -> str:
    ixx, ixy, ixz, iyy, iyz, izz = link.inertia
    return (f"  <link name={quoteattr(link.name)}>\n    <inertial>\n"
            f'      <origin xyz="{_v(link.com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{float(link.mass):.9g}"/>\n'
            f'      <inertia ixx="{ixx:.9g}" ixy="{ixy:.9g}" ixz="{ixz:.9g}" iyy="{iyy:.9g}" '
            f'iyz="{iyz:.9g}" izz="{izz:.9g}"/>\n    </inertial>\n  </link>\n')


def _joint(link: LinkSpec) -> str:
    j = link.joint
    assert j is not None and link.parent is not None
    name = j.name or link.name
    text = (f"  <joint name={quoteattr(name)} type={quoteattr(j.type)}>\n"
            f"    <parent link={quoteattr(link.parent)}/>\n"
            f"    <child link={quoteattr(link.name)}/>\n"
            f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>\n')
    if j.type != "fixed":
        text += f'    <axis xyz="{_v(j.axis)}"/>\n'
        lo, hi = j.limit if j.limit is not None else \
            ((-6.283185307, 6.283185307) if j.type == "revolute" else (-1.0, 1.0))
        text += (f'    <limit lower="{lo:.9g}" upper="{hi:.9g}" '
                 f'velocity="{j.max_velocity:.9g}" effort="{j.max_effort:.9g}"/>\n')
    return text + "  </joint>\n"


def inline_urdf(name: str, links: list[LinkSpec]) -> str:
    body = "".join(_link(link) for link in links)
    body += "".join(_joint(link) for link in links if link.parent is not None)
    return f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n{body}</robot>\n'


def robot_description(name: str, model: ModelSpec, config_dir: Path) -> str:
    """The URDF text of the robot (its file, already checked by the config's loader)."""
    if model.urdf is not None:
        return (config_dir / model.urdf).read_text(encoding="utf-8")
    return inline_urdf(name, model.links or [])


def root_link(model: ModelSpec, urdf: str) -> str:
    """The kinematic tree's root link (the base tf places in the world)."""
    if model.links:
        return next(link.name for link in model.links if link.parent is None)
    import xml.etree.ElementTree as ET

    root = ET.fromstring(urdf)
    children = {j.find("child").get("link") for j in root.iter("joint")  # type: ignore
                if j.find("child") is not None}
    return next(link.get("name") for link in root.iter("link")  # type: ignore[misc]
                if link.get("name") not in children)
