"""A bag that a 3-D viewer replays: /robot_description, /tf_static and /tf beside /joint_states.

What robot_state_publisher would publish, computed here from the URDF and each joint state and
written straight into the bag, so Foxglove's or RViz's 3-D panel shows the robot moving when the
bag is replayed, also where robot_state_publisher and tf2_msgs are not installed (the wheels).
"""

from __future__ import annotations

from cospeech_ros.ros.bag import BagRecorder
from cospeech_ros.ros.stamps import NS_PER_S, to_ns
from cospeech_ros_sim.transforms import RobotModel, Transform

TF_TYPE = 'tf2_msgs/msg/TFMessage'


class TransformRecorder:
    """Writes the robot's description and static transforms at once, and /tf per joint state."""

    def __init__(self, recorder: BagRecorder, urdf: str, now_ns: int) -> None:
        self.model = RobotModel(urdf)
        self.types = recorder.store.types
        self.write_tf = recorder.derived_topic('/tf', TF_TYPE)
        recorder.derived_topic('/robot_description', 'std_msgs/msg/String', latched=True)(
            self.types['std_msgs/msg/String'](data=urdf))
        recorder.derived_topic('/tf_static', TF_TYPE, latched=True)(
            self.tf_message(self.model.static_transforms(), now_ns))

    def joint_state(self, msg) -> None:
        """A sensor_msgs/JointState callback: its joints' transforms, stamped as the state is."""
        self.write_tf(self.tf_message(self.model.moving_transforms(dict(zip(msg.name, msg.position))),
                                      to_ns(msg.header.stamp)))

    def tf_message(self, transforms: list[Transform], stamp_ns: int):
        t = self.types
        stamp = t['builtin_interfaces/msg/Time'](sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S)
        return t[TF_TYPE](transforms=[
            t['geometry_msgs/msg/TransformStamped'](
                header=t['std_msgs/msg/Header'](stamp=stamp, frame_id=edge.parent),
                child_frame_id=edge.child,
                transform=t['geometry_msgs/msg/Transform'](
                    translation=t['geometry_msgs/msg/Vector3'](*map(float, edge.translation)),
                    rotation=t['geometry_msgs/msg/Quaternion'](*map(float, edge.quaternion))))
            for edge in transforms])
