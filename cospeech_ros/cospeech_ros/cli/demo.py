"""cospeech-demo: the whole pipeline with the simulated arm on one utterance, in real time.

Brings up prosody_node, gesture_node and sim_arm_node (the same as cospeech-bringup
--sim-arm), streams the speech into /robot_speech in 20 ms chunks at real time with a progress bar,
records every topic into a rosbag2 (MCAP) bag, and leaves in the output folder:

    demo.mp4          the generated skeleton next to the simulated robot, with the speech
    joints.png        the robot's joint angles against f0 and intensity over time
    bag/              all topics (ros2 bag play bag/ on a ROS install)
    summary.json      frames, trajectories accepted/rejected, limit violations, latency
"""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from cospeech_ros.cli.common import parser
from cospeech_ros.plotting import pyplot
from cospeech_ros.timebase import FRAME_PERIOD

EXAMPLES = '''\
  cospeech-demo                                   # an espeak-ng sentence, the shipped model, out/demo
  cospeech-demo --wav speech.wav -o out/mine      # your own speech
  cospeech-demo --model out/models/cgan.safetensors --realtime 2   # another model, twice as fast
'''

TEXT = ('Hello! I am a robot. When I speak, my arms move with the rhythm of my voice: a little '
        'higher when my pitch goes up, and bigger when I speak louder.')


def speech(out: Path, wav: str | None) -> Path:
    if wav:
        return Path(wav)
    path = out / 'utterance.wav'
    subprocess.run(['espeak-ng', '-v', 'en-us', '-s', '150', '-w', str(path), TEXT], check=True)
    return path


def run(out: Path, wav: str | None, model: str, realtime: float) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from tqdm import tqdm
    from trajectory_msgs.msg import JointTrajectory
    from visualization_msgs.msg import MarkerArray

    from cospeech_ros.features.audio import read_wav
    from cospeech_ros.nodes.bringup import build_nodes
    from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced
    from cospeech_ros.ros.bag import BagRecorder
    from cospeech_ros.ros.diagnostics import status_values
    from cospeech_ros_msgs.msg import AudioChunk, Prosody, SkeletonFrame

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    wav_path = speech(out, wav)
    audio = read_wav(wav_path)
    rclpy.init()
    nodes = build_nodes(model=model, use_sim_arm=True)
    demo = rclpy.create_node('cospeech_demo')
    controller = nodes[1].controller
    topics = {'/robot_speech': AudioChunk, '/prosody': Prosody,
              f'/{controller}/joint_trajectory': JointTrajectory,
              '/joint_states': JointState, '/skeleton': SkeletonFrame,
              '/visualization_marker_array': MarkerArray, '/diagnostics': DiagnosticArray}
    bag_path = out / 'bag'
    if bag_path.exists():
        import shutil
        shutil.rmtree(bag_path)
    recorder = BagRecorder(demo, bag_path, topics, sensor_topics=('/robot_speech',))
    log = {'prosody': [], 'joints': [], 'skeleton': [], 'status': [], 'trajectory': []}
    lock = threading.Lock()

    def keep(key):
        def callback(msg):
            with lock:
                log[key].append((time.monotonic(), msg))
        return callback

    keep_status = keep('status')

    def keep_arm_status(msg):
        if status_values(msg, 'sim_arm_node') is not None:
            keep_status(msg)

    demo.create_subscription(Prosody, '/prosody', keep('prosody'), 500)
    demo.create_subscription(JointState, '/joint_states', keep('joints'), 500)
    demo.create_subscription(SkeletonFrame, '/skeleton', keep('skeleton'), 500)
    demo.create_subscription(DiagnosticArray, '/diagnostics', keep_arm_status, 50)
    demo.create_subscription(JointTrajectory, f'/{controller}/joint_trajectory', keep('trajectory'), 500)
    publisher = demo.create_publisher(AudioChunk, '/robot_speech', qos_profile_sensor_data)
    executor = SingleThreadedExecutor()
    for node in [*nodes, demo]:
        executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    deadline = time.monotonic() + 30
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    step = int(0.02 * audio.sample_rate)
    start_ns = demo.get_clock().now().nanoseconds
    chunks = audio_chunks(audio.samples, audio.sample_rate, start_ns, step)
    started = publish_paced(publisher.publish, tqdm(chunks, desc='streaming speech', unit='chunk',
                                          total=-(-len(audio.samples) // step)),
                  audio.sample_rate, realtime)
    time.sleep(2.5)                       # the tail of the speech, then the glide to rest
    executor.shutdown()
    recorder.close()
    for node in [*nodes, demo]:
        node.destroy_node()
    rclpy.try_shutdown()
    return {'audio': audio, 'wav': wav_path, 'log': log, 'start_wall': started,
            'start_ns': start_ns, 'bag_messages': recorder.count, 'robot': nodes[1].robot}


def summarise(result: dict, out: Path) -> dict:
    from cospeech_ros.ros.diagnostics import status_values

    log = result['log']
    status = status_values(log['status'][-1][1], 'sim_arm_node') if log['status'] else {}
    voiced = [t for t, m in log['prosody'] if m.voiced]
    moving = [t for t, m in log['trajectory']
              if np.abs(np.array(m.points[-1].positions) - result['robot'].rest).max() > 0.02]
    summary = {
        'speech_seconds': round(result['audio'].duration, 2),
        'prosody_frames': len(log['prosody']),
        'trajectories_accepted': int(status.get('accepted', 0)),
        'trajectories_rejected': int(status.get('rejected', 0)),
        'limit_violations': int(status.get('limit_violations', 0)),
        'tracking_error_max_rad': float(status.get('tracking_error_max', 'nan')),
        'first_motion_after_first_voiced_frame_s':
            round(moving[0] - voiced[0], 3) if moving and voiced else None,
        'bag_messages': result['bag_messages'],
    }
    (out / 'summary.json').write_text(json.dumps(summary, indent=1))
    return summary


def plot_joints(result: dict, out: Path) -> Path:
    plt = pyplot()

    log, robot = result['log'], result['robot']
    t0 = result['start_wall']
    pt = np.array([t - t0 for t, _ in log['prosody']])
    f0 = np.array([m.f0 for _, m in log['prosody']])
    db = np.array([m.intensity for _, m in log['prosody']])
    jt = np.array([t - t0 for t, _ in log['joints']])
    q = np.array([m.position for _, m in log['joints']])
    fig, axes = plt.subplots(3, 1, figsize=(12, 8), dpi=90, sharex=True)
    axes[0].plot(pt, np.where(f0 > 0, f0, np.nan), color='tab:purple')
    axes[0].set_ylabel('f0 (Hz)')
    axes[1].plot(pt, db, color='tab:orange')
    axes[1].set_ylabel('intensity (dB)')
    for i, name in enumerate(robot.joint_names):
        axes[2].plot(jt, q[:, i], label=name, lw=1)
    axes[2].set_ylabel('joint angle (rad)')
    axes[2].set_xlabel('time since the speech started (s, arrival of messages)')
    axes[2].legend(fontsize=7, ncol=5)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f'{robot.name}: joint angles against prosody')
    fig.tight_layout()
    path = out / 'joints.png'
    fig.savefig(path)
    plt.close(fig)
    return path


def render_video(result: dict, out: Path) -> Path:
    """Left: the generated skeleton (SkeletonFrame); right: the simulated robot (joint states)."""
    log, t0 = result['log'], result['start_wall']
    skeleton = (np.array([t - t0 for t, _ in log['skeleton']]),
                np.array([[(p.x, p.y, p.z) for p in m.positions] for _, m in log['skeleton']]))
    joints = (np.array([t - t0 for t, _ in log['joints']]), np.array([m.position for _, m in log['joints']]))
    return write_video(out / 'demo.mp4', result['wav'], result['audio'].duration + 2.0, skeleton, joints,
                       result['robot'])


def write_video(path: Path, wav: Path, duration: float, skeleton: tuple, joints: tuple, robot) -> Path:
    """A 20 fps MP4 with `wav` as its sound, from 0 to `duration` s.

    Left the skeleton ((times s, (n, 11, 3) metres)), right the robot ((times s, (n, joints)
    rad)); each video frame shows the first sample at or after its time.
    """
    import shutil

    plt = pyplot()
    from tqdm import tqdm

    from cospeech_ros.motion.skeleton import BONES
    from cospeech_ros.retarget.urdf import arm_points

    times = np.arange(0, duration, FRAME_PERIOD)
    sk_t, sk = skeleton
    jt, q = joints
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.8), dpi=100)
    for ax, title in zip(axes, ('generated skeleton (front)', f'simulated {robot.name} (front)')):
        ax.set_xlim(0.6, -0.6)         # looking at the robot: its left on the right
        ax.set_ylim(-0.1, 0.9)
        ax.set_aspect('equal')
        ax.set_title(title)
        ax.axis('off')
    bones = [axes[0].plot([], [], '-', lw=3, color='tab:blue')[0] for _ in BONES]
    arm_lines = [axes[1].plot([], [], '-', lw=5, color='0.4')[0] for _ in range(5)]
    cmd = [shutil.which('ffmpeg'), '-y', '-loglevel', 'error', '-f', 'rawvideo', '-pix_fmt', 'rgba',
           '-s', '960x480', '-r', '20', '-i', '-', '-i', str(wav), '-c:a', 'aac',
           '-c:v', 'libx264', '-pix_fmt', 'yuv420p', str(path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    for t in tqdm(times, desc=path.name, unit='frame'):
        if len(sk_t):
            frame = sk[min(np.searchsorted(sk_t, t), len(sk) - 1)]
            for (a, b), line in zip(BONES, bones):
                line.set_data([frame[a, 1], frame[b, 1]], [frame[a, 2], frame[b, 2]])
        if len(jt):
            pts = arm_points(robot, q[min(np.searchsorted(jt, t), len(q) - 1)])
            chains = [('neck', 'head'), ('left_shoulder', 'left_elbow'), ('left_elbow', 'left_wrist'),
                      ('right_shoulder', 'right_elbow'), ('right_elbow', 'right_wrist')]
            for (a, b), line in zip(chains, arm_lines):
                line.set_data([pts[a][0, 1], pts[b][0, 1]], [pts[a][0, 2], pts[b][0, 2]])
        fig.canvas.draw()
        proc.stdin.write(np.asarray(fig.canvas.buffer_rgba()).tobytes())
    proc.stdin.close()
    proc.wait()
    plt.close(fig)
    return path


def main(argv=None) -> None:
    p = parser('cospeech-demo', __doc__, EXAMPLES)
    p.add_argument('-o', '--output', default='out/demo')
    p.add_argument('--wav', help='speech to use (default: an espeak-ng sentence)')
    p.add_argument('--model', default='', help='model bundle (default: the shipped one)')
    p.add_argument('--realtime', type=float, default=1.0, help='speed of the audio stream')
    args = p.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    result = run(out, args.wav, args.model, args.realtime)
    summary = summarise(result, out)
    plot_joints(result, out)
    render_video(result, out)
    print(json.dumps(summary, indent=1))
    print(f'look at {out}/demo.mp4, {out}/joints.png; the bag is {out}/bag')


if __name__ == '__main__':
    main()
