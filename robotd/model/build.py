"""Build the Pinocchio model of a config: from a URDF file or from the inline link tree."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robotd.config.load import LoadedConfig
from robotd.config.schema import LinkSpec
from robotd.yamlio import Source


def build_model(loaded: LoadedConfig) -> pin.Model | None:
    """The model with a free-flyer root (none when `fixed_base`), or None after recording
    problems on the source."""
    spec, src = loaded.config.model, loaded.src
    if spec is None:
        return None
    if spec.urdf is not None and spec.links is None:
        path = loaded.resolve(spec.urdf)
        if not path.is_file():
            return None  # already reported
        try:
            if spec.fixed_base:
                return pin.buildModelFromUrdf(str(path))
            return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            src.problem(("model", "urdf"), f"Pinocchio cannot read this URDF: {first}", spec.urdf,
                        "a valid URDF file")
            return None
    if spec.links is not None and spec.urdf is None:
        return _build_inline(spec.links, spec.fixed_base, src)
    return None


def _inertia_ok(link: LinkSpec, path: tuple, src: Source) -> bool:
    ixx, ixy, ixz, iyy, iyz, izz = link.inertia
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-12 + 1e-9 * float(np.max(np.abs(eig)))
    if eig[0] < -tol or eig[2] > eig[0] + eig[1] + tol:
        src.problem(path + ("inertia",), "not a physical inertia (must be positive semi-definite "
                    "and meet the triangle inequality)", list(link.inertia),
                    "principal moments a, b, c ≥ 0 with a + b ≥ c")
        return False
    return True


def _build_inline(links: list[LinkSpec], fixed_base: bool, src: Source) -> pin.Model | None:
    by_name: dict[str, int] = {}
    ok = True
    for i, link in enumerate(links):
        path = ("model", "links", i)
        if link.name is None:
            ok = False
            continue
        if link.name in by_name:
            src.problem(path + ("name",), f"link name already used by links[{by_name[link.name]}]",
                        link.name, "unique link names")
            ok = False
        by_name.setdefault(link.name, i)
        ok &= _inertia_ok(link, path, src)
        if link.parent is None:
            if link.joint is not None:
                src.problem(path + ("joint",), "the root link has no joint", expected="no `joint`")
                ok = False
            continue
        if link.joint is None:
            src.problem(path + ("joint",), "missing required key",
                        expected="a joint to the parent link (type, axis, xyz, rpy)")
            ok = False
            continue
        j = link.joint
        if j.type != "fixed" and np.linalg.norm(j.axis) < 1e-9:
            src.problem(path + ("joint", "axis"), "axis has zero length", list(j.axis),
                        "a non-zero 3-vector")
            ok = False
        if j.limit is not None and not j.limit[0] < j.limit[1]:
            src.problem(path + ("joint", "limit"), "limit not ordered", list(j.limit),
                        "[lower, upper], lower < upper")
            ok = False
    roots = [i for i, link in enumerate(links) if link.parent is None and link.name is not None]
    if len(roots) != 1:
        src.problem(("model", "links"), f"{len(roots)} root links (links without a parent)",
                    [links[i].name for i in roots], "exactly one root link")
        return None
    for i, link in enumerate(links):
        if link.parent is not None and link.parent not in by_name:
            src.problem(("model", "links", i, "parent"), "unknown parent link", link.parent,
                        "the name of another link")
            ok = False
    if not ok:
        return None
    # Depth-first from the root in file order (as Pinocchio's URDF parser does), so parents are
    # built before children and each limb's joints are contiguous; links never reached sit on a
    # cycle.
    children: dict[str, list[int]] = {}
    for i, link in enumerate(links):
        if link.parent is not None:
            children.setdefault(link.parent, []).append(i)
    order, stack = [], [roots[0]]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children.get(links[i].name, [])))
    if len(order) != len(links):
        missing = [links[i].name for i in range(len(links)) if i not in order]
        src.problem(("model", "links"), "links form a cycle", missing, "a tree")
        return None

    model = pin.Model()
    if fixed_base:
        root_joint, root_frame = 0, 0
    else:
        root_joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
        root_frame = model.addJointFrame(root_joint, 0)
    link_frame: dict[str, int] = {}
    for i in order:
        link = links[i]
        inertia = _inertia(link)
        if link.parent is None:
            model.appendBodyToJoint(root_joint, inertia, pin.SE3.Identity())
            link_frame[link.name] = model.addBodyFrame(link.name, root_joint, pin.SE3.Identity(),
                                                       root_frame)
            continue
        parent = model.frames[link_frame[link.parent]]
        j = link.joint
        placement = parent.placement * pin.SE3(pin.rpy.rpyToMatrix(np.array(j.rpy)),
                                               np.array(j.xyz))
        jname = j.name or link.name
        if j.type == "fixed":
            jf = model.addFrame(pin.Frame(jname, parent.parentJoint, link_frame[link.parent],
                                          placement, pin.FrameType.FIXED_JOINT))
            model.appendBodyToJoint(parent.parentJoint, inertia, placement)
            link_frame[link.name] = model.addBodyFrame(link.name, parent.parentJoint, placement, jf)
            continue
        axis = np.array(j.axis, dtype=float) / np.linalg.norm(j.axis)
        jmodel = (pin.JointModelRevoluteUnaligned(axis) if j.type == "revolute"
                  else pin.JointModelPrismaticUnaligned(axis))
        default = 2 * np.pi if j.type == "revolute" else 1.0
        lo, hi = j.limit if j.limit is not None else (-default, default)
        jid = model.addJoint(parent.parentJoint, jmodel, placement, jname,
                             np.array([j.max_effort]), np.array([j.max_velocity]),
                             np.array([lo]), np.array([hi]))
        jf = model.addJointFrame(jid, link_frame[link.parent])
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        link_frame[link.name] = model.addBodyFrame(link.name, jid, pin.SE3.Identity(), jf)
    return model


def _inertia(link: LinkSpec) -> pin.Inertia:
    ixx, ixy, ixz, iyy, iyz, izz = link.inertia
    rot = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return pin.Inertia(link.mass, np.array(link.com, dtype=float), rot)
