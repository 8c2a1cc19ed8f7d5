"""The laser's mounting on the robot from ROS's static transforms (``/tf_static``): the chain
base_link → … → the scan's ``frame_id``, composed in the plane. No rclpy here (a
``tf2_msgs/TFMessage`` is read by its fields), so the rule is tested without tf2_msgs, which
has no wheel on the package index."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ros2_bridge.conversions import BadInput, Mount, compose, yaw_of

MAX_TILT = 0.05  # rad: a laser rolled or pitched more than this does not scan the plane


class StaticFrames:
    """The static transforms heard so far, each child frame with its parent."""

    def __init__(self) -> None:
        self._parents: dict[str, tuple[str, tuple[float, float, float]]] = {}

    def add(self, parent: str, child: str, translation: Sequence[float],
            rotation: Sequence[float]) -> None:
        """One transform parent → child (translation x, y, z in m; rotation as a quaternion
        x, y, z, w); :class:`BadInput` for one the stack cannot use in the plane."""
        if not parent or not child or parent == child:
            raise BadInput(f"static transform {parent!r} → {child!r}: two frames needed")
        if not all(math.isfinite(v) for v in (*translation, *rotation)):
            raise BadInput(f"static transform {parent!r} → {child!r} holds NaN or inf")
        qx, qy, qz, qw = rotation
        norm = qx * qx + qy * qy + qz * qz + qw * qw
        if norm == 0.0:
            raise BadInput(f"static transform {parent!r} → {child!r}: zero quaternion")
        # The child's z axis in the parent: tilted, the laser's beams leave the plane.
        up = (1.0 - 2.0 * (qx * qx + qy * qy) / norm)
        if math.acos(max(-1.0, min(1.0, up))) > MAX_TILT:
            raise BadInput(f"static transform {parent!r} → {child!r} is tilted or upside "
                           f"down: only a level laser scans the plane")
        self._parents[child] = (parent, (translation[0], translation[1], yaw_of(*rotation)))

    def mount(self, base: str, frame: str) -> Mount | None:
        """``frame`` on ``base`` (the laser's mounting), or None when the transforms do not
        link them (or link them only through no transform at all: the same frame)."""
        pose, current, seen = (0.0, 0.0, 0.0), frame, set()
        while current != base:
            if current in seen or current not in self._parents:
                return None
            seen.add(current)
            parent, step = self._parents[current]
            pose = compose(step, pose)
            current = parent
        return Mount(*pose) if seen else None


def add_message(frames: StaticFrames, message: Any) -> list[BadInput]:
    """Every transform of a ``tf2_msgs/TFMessage`` into ``frames``; why each refused one
    was."""
    refused = []
    for stamped in message.transforms:
        t, r = stamped.transform.translation, stamped.transform.rotation
        try:
            frames.add(stamped.header.frame_id, stamped.child_frame_id, (t.x, t.y, t.z),
                       (r.x, r.y, r.z, r.w))
        except BadInput as error:
            refused.append(error)
    return refused
