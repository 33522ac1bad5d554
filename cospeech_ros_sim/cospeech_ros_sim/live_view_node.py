"""live_view_node: the robot and the generated skeleton, live, in Foxglove, without RViz.

For installs without RViz or foxglove_bridge (the ROS wheels from PyPI): a Foxglove WebSocket
server (the Foxglove SDK) on ws://HOST:PORT that Foxglove (app.foxglove.dev or the desktop app:
Open connection -> Foxglove WebSocket) shows in its 3-D panel. Channels:

    /tf        foxglove.FrameTransforms: every link of the robot's URDF, per joint state
    /robot     foxglove.SceneUpdate: the URDF's box, cylinder and sphere visuals, each in its link
    /skeleton  foxglove.SceneUpdate: the generated skeleton (SkeletonFrame), joints and bones

The robot is the URDF of `robot` (NAO's and Pepper's head and arm chain, or the simulated body
generated from its config, as sim.launch.py shows it) or the URDF in `robot_description_file`
(mesh visuals are not drawn; their frames are).
"""

from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import JointState

from cospeech_ros.motion.skeleton import BONES
from cospeech_ros.nodes import parameters
from cospeech_ros.ros.node_tools import spin_node
from cospeech_ros_msgs.msg import SkeletonFrame
from cospeech_ros_sim.transforms import RobotModel

INSTALL = 'pip install foxglove-sdk (requirements/sim.txt; `make demo` installs it)'
SCENE_PERIOD_S = 1.0        # the robot's visuals again, for viewers that connect later


def robot_description(robot: str, path: str) -> str:
    if path:
        with open(path) as f:
            return f.read()
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros.retarget.urdf import robot_description as description

    return description(RobotConfig.load(robot))


class LiveViewNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('live_view_node', **kwargs)
        parameters.declare(self, 'live_view_node')
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        try:
            import foxglove
            from foxglove import channels, messages
        except ImportError as err:
            raise ValueError(f'live_view_node needs the Foxglove SDK ({err}): {INSTALL}') from err
        self.fox = messages
        self.model = RobotModel(robot_description(p('robot'), p('robot_description_file')))
        self.static = self.model.static_transforms()       # the fixed joints', the same every time
        if self.model.meshes:
            self.get_logger().info(f'mesh visuals are not drawn, only their frames: '
                                   f'{", ".join(self.model.meshes)}')
        try:
            self.server = foxglove.start_server(name='cospeech_ros', host=p('host'), port=p('port'))
        except RuntimeError as err:     # FoxgloveError: a port in use, an address not here
            raise ValueError(f'cannot listen on {p("host")}:{p("port")}: {err}') from err
        self.tf = channels.FrameTransformsChannel('/tf')
        self.robot_scene = channels.SceneUpdateChannel('/robot')
        self.skeleton_scene = channels.SceneUpdateChannel('/skeleton')
        self.period_ns = int(1e9 / p('rate'))
        self.last_sent_ns = 0
        self.create_subscription(JointState, 'joint_states', self.on_joint_state, 10)
        self.create_subscription(SkeletonFrame, 'skeleton', self.on_skeleton, 10)
        self.create_timer(SCENE_PERIOD_S, self.publish_robot)
        self.publish_robot()
        self.get_logger().info(f'live view on ws://{p("host")}:{self.server.port}: open it in Foxglove '
                               f'(Open connection -> Foxglove WebSocket), 3D panel, fixed frame '
                               f'{self.model.root}')

    @property
    def port(self) -> int:
        return self.server.port

    def on_joint_state(self, msg: JointState) -> None:
        now = time.monotonic_ns()
        if now - self.last_sent_ns < self.period_ns:
            return
        self.last_sent_ns = now
        m = self.fox
        stamp = m.Timestamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        positions = dict(zip(msg.name, msg.position))
        edges = self.static + self.model.moving_transforms(positions)
        self.tf.log(m.FrameTransforms(transforms=[
            m.FrameTransform(timestamp=stamp, parent_frame_id=e.parent, child_frame_id=e.child,
                             translation=m.Vector3(**dict(zip('xyz', map(float, e.translation)))),
                             rotation=m.Quaternion(**dict(zip('xyzw', map(float, e.quaternion)))))
            for e in edges]))

    def publish_robot(self) -> None:
        m = self.fox
        entities = {}
        for v in self.model.visuals:
            pose = m.Pose(position=m.Vector3(**dict(zip('xyz', map(float, v.xyz)))),
                          orientation=m.Quaternion(**dict(zip('xyzw', map(float, v.quaternion)))))
            size = m.Vector3(**dict(zip('xyz', map(float, v.size))))
            color = m.Color(**dict(zip('rgba', map(float, v.rgba))))
            entity = entities.setdefault(v.link, {'cubes': [], 'cylinders': [], 'spheres': []})
            if v.shape == 'box':
                entity['cubes'].append(m.CubePrimitive(pose=pose, size=size, color=color))
            elif v.shape == 'cylinder':
                entity['cylinders'].append(m.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0,
                                                               top_scale=1.0, color=color))
            else:
                entity['spheres'].append(m.SpherePrimitive(pose=pose, size=size, color=color))
        self.robot_scene.log(m.SceneUpdate(entities=[
            m.SceneEntity(frame_id=link, id=f'robot/{link}', frame_locked=True, **shapes)
            for link, shapes in entities.items()]))

    def on_skeleton(self, msg: SkeletonFrame) -> None:
        m = self.fox
        points = [m.Point3(x=p.x, y=p.y, z=p.z) for p in msg.positions]
        if len(points) <= max(max(bone) for bone in BONES):
            return
        joint, bone = m.Color(r=0.9, g=0.3, b=0.2, a=1.0), m.Color(r=0.2, g=0.5, b=0.9, a=1.0)
        self.skeleton_scene.log(m.SceneUpdate(entities=[m.SceneEntity(
            timestamp=m.Timestamp(msg.header.stamp.sec, msg.header.stamp.nanosec),
            frame_id=msg.header.frame_id, id='skeleton',
            lines=[m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, thickness=0.015,
                                   points=[points[i] for b in BONES for i in b], color=bone)],
            spheres=[m.SpherePrimitive(pose=m.Pose(position=m.Vector3(x=p.x, y=p.y, z=p.z),
                                                   orientation=m.Quaternion(w=1.0)),
                                       size=m.Vector3(x=0.04, y=0.04, z=0.04), color=joint)
                     for p in points])]))

    def destroy_node(self) -> None:
        server = getattr(self, 'server', None)      # none when the constructor failed before it
        if server is not None:
            server.stop()
        super().destroy_node()


def main(args=None) -> None:
    spin_node(LiveViewNode, args, 'live_view_node')


if __name__ == '__main__':
    main()
