"""The motion capture clip's person in the scene (`robotd studio --mocap`): its bones as line
segments and its joints as small spheres (one instanced mesh), under one frame node that puts
it beside the robot (or over it), with a label of the clip time shown."""

from __future__ import annotations

import numpy as np
import trimesh
import viser

PERSON = (20, 150, 150)  # teal: no other mark of the scene has it

_SPHERE = trimesh.creation.icosahedron()  # the joints' small spheres: unit radius, 20 faces
_VERTICES = np.asarray(_SPHERE.vertices, dtype=float)
_FACES = np.asarray(_SPHERE.faces, dtype=np.uint32)


class PersonFigure:
    """`bones` line segments and `joints` spheres in `server`'s scene under /mocap/person, sized
    for a robot `height` m tall; `draw` moves them (the last segments drawn: `segments`)."""

    ROOT = "/mocap/person"

    def __init__(self, server: viser.ViserServer, bones: int, joints: int, height: float):
        self.server = server
        scene = server.scene
        self.root = scene.add_frame(self.ROOT, show_axes=False)
        self.bones = scene.add_line_segments(f"{self.ROOT}/bones",
                                             np.zeros((bones, 2, 3), dtype=np.float32), PERSON,
                                             thickness=0.012 * height)
        self.joints = scene.add_batched_meshes_simple(
            f"{self.ROOT}/joints", (0.018 * height * _VERTICES).astype(np.float32), _FACES,
            batched_wxyzs=np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32),
                                  (joints, 1)),
            batched_positions=np.zeros((joints, 3), dtype=np.float32), batched_colors=PERSON,
            lod="off", cast_shadow=False, receive_shadow=False)
        self.label = scene.add_label(f"{self.ROOT}/label", "", position=(0.0, 0.0, 1.1 * height),
                                     font_screen_scale=0.8)
        self.segments = np.zeros((bones, 2, 3))
        self.drawn = 0  # poses drawn

    def draw(self, segments: np.ndarray, joints: np.ndarray, offset: tuple[float, float, float],
             visible: bool, label: str) -> None:
        """The person's bones (B × 2 × 3) and joints (J × 3) in the robot's ground frame, shifted
        by `offset` (m); hidden unless `visible` (one atomic batch)."""
        with self.server.atomic():
            self.root.visible = visible
            self.root.position = offset
            if visible:
                self.bones.points = np.asarray(segments, dtype=np.float32)
                self.joints.batched_positions = np.asarray(joints, dtype=np.float32)
                self.label.text = label
        self.segments = np.array(segments, dtype=float)
        self.drawn += 1
