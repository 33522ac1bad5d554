"""The generated skeleton as a SkeletonFrame and as RViz markers."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from cospeech_ros.motion.skeleton import BONES, JOINT_NAMES
from cospeech_ros.ros.stamps import duration_msg, time_msg
from cospeech_ros_msgs.msg import SkeletonFrame

NAMESPACE = 'cospeech_skeleton'
JOINT_COLOR = ColorRGBA(r=0.9, g=0.3, b=0.2, a=1.0)
BONE_COLOR = ColorRGBA(r=0.2, g=0.5, b=0.9, a=1.0)


def skeleton_frame(joints_m: np.ndarray, header: Header, audio_ns: int = 0) -> SkeletonFrame:
    """(11, 3) metres (REP 103) -> SkeletonFrame; `audio_ns`: the audio frame it comes from."""
    return SkeletonFrame(header=header, joint_names=list(JOINT_NAMES), audio_stamp=time_msg(audio_ns),
                         positions=[Point(x=x, y=y, z=z) for x, y, z in np.asarray(joints_m, float).tolist()])


def skeleton_markers(joints_m: np.ndarray, header: Header, lifetime_s: float = 0.3) -> MarkerArray:
    """DELETEALL, then the joints as a SPHERE_LIST and the bones as a LINE_LIST."""
    if not np.all(np.isfinite(joints_m)):
        raise ValueError('skeleton holds NaN or Inf: no markers')
    clear = Marker(header=header, ns=NAMESPACE, id=0, action=Marker.DELETEALL)
    points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(joints_m, float).tolist()]
    spheres = Marker(header=header, ns=NAMESPACE, id=1, type=Marker.SPHERE_LIST,
                     action=Marker.ADD, points=points, color=JOINT_COLOR)
    spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.04
    bones = Marker(header=header, ns=NAMESPACE, id=2, type=Marker.LINE_LIST, action=Marker.ADD,
                   points=[points[i] for bone in BONES for i in bone], color=BONE_COLOR)
    bones.scale.x = 0.015
    for marker in (spheres, bones):
        marker.pose.orientation.w = 1.0
        marker.lifetime = duration_msg(lifetime_s)
    return MarkerArray(markers=[clear, spheres, bones])
