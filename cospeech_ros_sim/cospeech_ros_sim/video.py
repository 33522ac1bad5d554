"""The demos' videos: the generated skeleton and the robot in 3-D, with the speech under them.

Two 3-D views from the same oblique camera (in front of the robot, to its left, a little above):
the skeleton gesture_node generated (SkeletonFrame) and the robot as its URDF draws it, moved by
the joint states it reported; under them the speech's waveform with a cursor at the frame's
time. Rendered headless with matplotlib (Agg) and piped to ffmpeg with the sound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_sim.plotting import ffmpeg_video, pyplot
from cospeech_ros_sim.transforms import RobotModel

# the camera: azimuth from the robot's front (+x) toward its left (+y), elevation (degrees)
AZIMUTH, ELEVATION = 35.0, 14.0
SIZE_PX = (1280, 720)
# line width (points) per metre of a cylinder's radius, in a view 1 m across
LINE_WIDTH_PER_M = 130.0


def drawn_body(robot):
    """The body to draw, its name, and a map from a joint state to its joint positions.

    `robot`'s URDF (retarget/urdf.py's robot_description: NAO's and Pepper's own head and arm
    chain, the sim body's generated one); for a config with none, the simulated body at the
    canonical angles the robot's joints drive (robot angle = offset + sign * canonical).
    """
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros.retarget.urdf import robot_description, urdf_for

    try:
        model = RobotModel(robot_description(robot))
        return model, robot.name, lambda q: dict(zip(robot.joint_names, q))
    except ValueError:
        body = RobotModel(urdf_for(RobotConfig.load('sim')))
        angles = [j.angle for j in robot.joints]
        sign = np.array([j.sign for j in robot.joints])
        offset = np.array([j.offset for j in robot.joints])
        return (body, f"{robot.name}'s joints on the simulated body",
                lambda q: dict(zip(angles, (np.asarray(q) - offset) / sign)))


def robot_segments(model: RobotModel, positions: dict) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(start, end, radius) in the root frame for each cylinder of the URDF.

    A URDF without cylinders (meshes) is drawn as its kinematic tree: a line per joint.
    """
    from scipy.spatial.transform import Rotation

    poses = model.link_poses(positions)
    segments = []
    for v in model.visuals:
        if v.shape != 'cylinder':
            continue
        origin, rotation = poses[v.link]
        local = Rotation.from_quat(v.quaternion)
        half = local.apply([0.0, 0.0, v.size[2] / 2])
        centre = origin + rotation.apply(v.xyz)
        segments.append((centre - rotation.apply(half), centre + rotation.apply(half), v.size[0] / 2))
    if not segments:       # a URDF of meshes: its kinematic tree as sticks
        segments += [(poses[j.parent][0], poses[j.child][0], 0.01) for j in model.joints]
    return segments


def view_bounds(points: np.ndarray, margin: float = 0.12) -> tuple[tuple[float, float], ...]:
    """A cube around every point a view will draw ((n, 3) m) and the floor (z = 0) under them."""
    lo = np.minimum(points.min(axis=0), [np.inf, np.inf, 0.0])
    hi = points.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * (1 + margin)
    centre[2] = max(centre[2], lo[2] + half)        # the floor stays at the bottom of the view
    return tuple((float(c - half), float(c + half)) for c in centre)


def floor(ax, bounds) -> None:
    """A floor grid under the robot and an arrow where it faces, instead of the 3-D panes and ticks.

    Those cost three quarters of a frame's drawing and say little in a fixed view.
    """
    ax.set_axis_off()
    (x0, x1), (y0, y1), (z0, _) = bounds
    for x in np.linspace(x0, x1, 12):
        ax.plot([x, x], [y0, y1], [z0, z0], color='0.88', lw=0.8)
    for y in np.linspace(y0, y1, 12):
        ax.plot([x0, x1], [y, y], [z0, z0], color='0.88', lw=0.8)
    (cx, cy), span = ((x0 + x1) / 2, (y0 + y1) / 2), x1 - x0
    ax.plot([cx + 0.1 * span, cx + 0.35 * span], [cy, cy], [z0, z0], color='tab:green', lw=2)
    ax.text(cx + 0.38 * span, cy, z0, 'front', color='tab:green', fontsize=9)


def write_video(path: Path, wav: Path, duration: float, skeleton: tuple, joints: tuple, robot,
                title: str = '') -> Path:
    """A 20 fps MP4 with `wav` as its sound, from 0 to `duration` s.

    `skeleton`: (times s, (n, 11, 3) metres in the robot's base frame); `joints`: (times s,
    (n, joints) rad in `robot.joint_names` order). Each video frame shows the last sample at or
    before its time.
    """
    from tqdm import tqdm

    from cospeech_ros.features.audio import read_wav
    from cospeech_ros.motion.skeleton import BONES

    plt = pyplot()
    model, body_name, angles_of = drawn_body(robot)
    audio = read_wav(wav)
    sk_t, sk = skeleton
    jt, q = joints
    dpi = 100
    fig = plt.figure(figsize=(SIZE_PX[0] / dpi, SIZE_PX[1] / dpi), dpi=dpi)
    grid = fig.add_gridspec(2, 2, height_ratios=(4.2, 1.0), hspace=0.08, wspace=0.0,
                            left=0.04, right=0.98, top=0.9, bottom=0.09)
    states = q if len(q) else np.zeros((1, len(robot.joint_names)))
    robot_points = np.array([end for s in states[::max(1, len(states) // 200)]
                             for segment in robot_segments(model, angles_of(s)) for end in segment[:2]])
    bounds = [view_bounds(sk.reshape(-1, 3) if len(sk) else robot_points), view_bounds(robot_points)]
    views = [fig.add_subplot(grid[0, k], projection='3d') for k in range(2)]
    for ax, name, box in zip(views, ('generated skeleton (SkeletonFrame)',
                                     f'robot: {body_name} (its URDF, from /joint_states)'), bounds):
        ax.set_title(name, fontsize=12)
        ax.view_init(elev=ELEVATION, azim=AZIMUTH)
        ax.set_xlim(*box[0])
        ax.set_ylim(*box[1])
        ax.set_zlim(*box[2])
        ax.set_box_aspect([1, 1, 1], zoom=1.45)
        floor(ax, box)
    if title:
        fig.suptitle(title, fontsize=13)
    speech = fig.add_subplot(grid[1, :])
    t_audio = np.arange(len(audio.samples)) / audio.sample_rate
    step = max(1, len(audio.samples) // 4000)
    speech.plot(t_audio[::step], audio.samples[::step], lw=0.6, color='0.35')
    speech.set_xlim(0, duration)
    speech.set_yticks([])
    speech.set_xlabel('time (s)')
    speech.set_ylabel('speech', fontsize=9)
    # what moves is drawn over a picture of what does not (the camera never moves): blitting
    cursor = speech.axvline(0.0, color='tab:red', lw=1.5, animated=True)
    bones = [views[0].plot([], [], [], '-', lw=3, color='tab:blue', animated=True)[0] for _ in BONES]
    skeleton_joints = views[0].plot([], [], [], 'o', ms=4, color='tab:red', animated=True)[0]
    segments = robot_segments(model, angles_of(q[0]) if len(q) else {})
    per_m = LINE_WIDTH_PER_M / (bounds[1][0][1] - bounds[1][0][0])
    links = [views[1].plot([], [], [], '-', color='0.45', solid_capstyle='round', animated=True,
                           lw=max(2.0, per_m * radius))[0] for _, _, radius in segments]
    clock = speech.text(0.995, 0.9, '', transform=speech.transAxes, ha='right', va='top', fontsize=9,
                        animated=True)
    moving = [cursor, clock, skeleton_joints, *bones, *links]
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    with ffmpeg_video(path, fig, 1 / FRAME_PERIOD, wav, ['-preset', 'veryfast']) as add_frame:
        for t in tqdm(np.arange(0, duration, FRAME_PERIOD), desc=path.name, unit='frame'):
            if len(sk_t):
                frame = sk[max(0, np.searchsorted(sk_t, t, side='right') - 1)]
                for (a, b), line in zip(BONES, bones):
                    line.set_data_3d(*frame[[a, b]].T)
                skeleton_joints.set_data_3d(*frame.T)
            if len(jt):
                state = q[max(0, np.searchsorted(jt, t, side='right') - 1)]
                for (start, end, _), line in zip(robot_segments(model, angles_of(state)), links):
                    line.set_data_3d(*np.stack([start, end]).T)
            cursor.set_xdata([t, t])
            clock.set_text(f'{t:5.2f} s')
            fig.canvas.restore_region(background)
            for artist in moving:
                fig.draw_artist(artist)
            add_frame()
    return path
