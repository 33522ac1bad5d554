"""cospeech-demo: the whole pipeline with the simulated arm on one utterance, in real time.

Brings up prosody_node, gesture_node and sim_arm_node (the same as cospeech-bringup
--sim-arm), streams the speech into /robot_speech in 20 ms chunks at real time with a progress bar,
records every topic into a rosbag2 (MCAP) bag. The utterance is spoken twice (--repeat), with a
pause, so the same speech shows the model's two motions for it. Leaves in the output folder:

    demo.mp4          the generated skeleton beside the simulated robot in 3-D, with the speech
    joints.png        the robot's joint angles against f0 and intensity over time
    repeat.png        the hands' heights in each repetition of the utterance, over each other
    bag/              all topics, with /robot_description, /tf_static and /tf for a 3-D view
                      (ros2 bag play bag/ on a ROS install; Foxglove opens it as it is)
    summary.json      frames, trajectories accepted/rejected, limit violations (the simulated
                      controller's count and one from outside the nodes), late and unsent
                      trajectories, latency, the distance between the repetitions' motions,
                      and the verdict

It ends with one line: OK, or DEGRADED and why (a run on a computer too busy for it).
"""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from cospeech_ros.cli.common import fail, input_file, output_folder, parser
from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_sim.plotting import pyplot

EXAMPLES = '''\
  cospeech-demo                                   # an espeak-ng sentence, the shipped model, out/demo
  cospeech-demo --wav speech.wav -o out/mine      # your own speech
  cospeech-demo --model out/models/cgan.safetensors --realtime 2   # another model, twice as fast
'''

TEXT = ('Hello! I am a robot. When I speak, my arms move with the rhythm of my voice: a little '
        'higher when my pitch goes up, and bigger when I speak louder.')


PAUSE_S = 2.5     # between repetitions: longer than gesture_node's rest_after and its context


def speech(out: Path, wav: str | None, repeat: int) -> tuple[Path, float]:
    """The WAV to stream (the utterance `repeat` times with pauses) and one repetition's period."""
    from cospeech_ros.features.audio import Audio, read_wav, write_wav

    once = Path(wav) if wav else out / 'utterance.wav'
    if not wav:
        subprocess.run(['espeak-ng', '-v', 'en-us', '-s', '150', '-w', str(once), TEXT], check=True)
    audio = read_wav(once)
    period = audio.duration + PAUSE_S
    if repeat == 1:
        return once, period
    pause = np.zeros(round(PAUSE_S * audio.sample_rate))
    samples = np.concatenate([np.concatenate([audio.samples, pause])] * (repeat - 1)
                             + [audio.samples])
    path = out / f'utterance_x{repeat}.wav'
    write_wav(path, Audio(samples, audio.sample_rate))
    return path, period


def repetition_motions(frames: list[tuple[int, np.ndarray]], start_ns: int, period_s: float,
                       repeat: int) -> list[dict[int, np.ndarray]]:
    """Skeleton frames ((audio stamp ns, (11, 3) m)) -> per repetition {frame index: pose}.

    The held pose of a glide (audio stamp 0) belongs to none.
    """
    out = [{} for _ in range(repeat)]
    for stamp, pose in frames:
        if stamp <= 0:
            continue
        t = (stamp - start_ns) * 1e-9
        r = int(t // period_s)
        if 0 <= r < repeat:
            out[r][round((t - r * period_s) / FRAME_PERIOD)] = pose
    return out


def repetition_distance_cm(motions: list[dict[int, np.ndarray]]) -> float | None:
    """Mean over the frames both have of the mean joint distance of repetitions 1 and 2 (cm)."""
    if len(motions) < 2:
        return None
    common = sorted(set(motions[0]) & set(motions[1]))
    if not common:
        return None
    a = np.stack([motions[0][k] for k in common])
    b = np.stack([motions[1][k] for k in common])
    return float(np.mean(np.linalg.norm(a - b, axis=-1)) * 100)


def run(out: Path, wav: str | None, model: str, realtime: float, repeat: int = 2) -> dict:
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
    from cospeech_ros.retarget.urdf import robot_description
    from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced
    from cospeech_ros.ros.bag import BagRecorder
    from cospeech_ros.ros.diagnostics import status_values
    from cospeech_ros.ros.watch import PipelineWatch
    from cospeech_ros_msgs.msg import AudioChunk, Prosody, SkeletonFrame
    from cospeech_ros_sim.bag_transforms import TransformRecorder

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    wav_path, period = speech(out, wav, repeat)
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
    transforms = TransformRecorder(recorder, robot_description(nodes[1].robot),
                                   demo.get_clock().now().nanoseconds)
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
    keep_joints = keep('joints')

    def on_joint_state(msg):        # one subscription: kept for the figures, and its /tf written
        keep_joints(msg)
        transforms.joint_state(msg)

    demo.create_subscription(JointState, '/joint_states', on_joint_state, 500)
    demo.create_subscription(SkeletonFrame, '/skeleton', keep('skeleton'), 500)
    demo.create_subscription(DiagnosticArray, '/diagnostics', keep_arm_status, 50)
    demo.create_subscription(JointTrajectory, f'/{controller}/joint_trajectory', keep('trajectory'), 500)
    watch = PipelineWatch(demo, nodes[1].robot, controller)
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
    chunks = audio_chunks(audio.samples, audio.sample_rate, start_ns, step, end_of_stream=True)
    started = publish_paced(publisher.publish, tqdm(chunks, desc='streaming speech', unit='chunk',
                                          total=-(-len(audio.samples) // step)),
                  audio.sample_rate, realtime)
    time.sleep(2.5)                       # the tail of the speech, then the glide to rest
    pipeline = watch.summary()
    executor.shutdown()
    recorder.close()
    for node in [*nodes, demo]:
        node.destroy_node()
    rclpy.try_shutdown()
    return {'audio': audio, 'wav': wav_path, 'log': log, 'start_wall': started,
            'start_ns': start_ns, 'bag_messages': recorder.count, 'robot': nodes[1].robot,
            'period': period, 'repeat': repeat, 'model': nodes[1].bundle, 'pipeline': pipeline}


def summarise(result: dict, out: Path) -> dict:
    from cospeech_ros.ros.diagnostics import status_values
    from cospeech_ros.ros.watch import verdict

    log = result['log']
    status = status_values(log['status'][-1][1], 'sim_arm_node') if log['status'] else {}
    voiced = [t for t, m in log['prosody'] if m.voiced]
    moving = [t for t, m in log['trajectory']
              if np.abs(np.array(m.points[-1].positions) - result['robot'].rest).max() > 0.02]
    ok, line = verdict(result['pipeline'])
    summary = {
        'verdict': line,
        'ok': ok,
        'speech_seconds': round(result['audio'].duration, 2),
        'prosody_frames': len(log['prosody']),
        'trajectories_accepted': int(status.get('accepted', 0)),
        'trajectories_rejected': int(status.get('rejected', 0)),
        'limit_violations': int(status.get('limit_violations', 0)),
        'tracking_error_max_rad': float(status.get('tracking_error_max', 'nan')),
        'first_motion_after_first_voiced_frame_s':
            round(moving[0] - voiced[0], 3) if moving and voiced else None,
        'bag_messages': result['bag_messages'],
        'repetitions': result['repeat'],
        'model_kind': result['model'].kind,
        'model': result['model'].description,
        'repetition_distance_cm': _round(repetition_distance_cm(_motions(result))),
        'pipeline': result['pipeline'],
    }
    (out / 'summary.json').write_text(json.dumps(summary, indent=1))
    return summary


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 2)


def _motions(result: dict) -> list[dict[int, np.ndarray]]:
    from cospeech_ros.ros.stamps import to_ns

    frames = [(to_ns(m.audio_stamp), np.array([(p.x, p.y, p.z) for p in m.positions]))
              for _, m in result['log']['skeleton']]
    return repetition_motions(frames, result['start_ns'], result['period'], result['repeat'])


def plot_repetitions(result: dict, out: Path) -> Path:
    """Each hand's height over one repetition's time, one line per repetition."""
    from cospeech_ros.motion.skeleton import JOINT_NAMES

    plt = pyplot()
    motions = _motions(result)
    # the frames every repetition has: each line the same stretch of the speech
    frames = sorted(set.intersection(*(set(m) for m in motions))) if motions else []
    base = JOINT_NAMES.index('Spine')     # the skeleton's lowest joint, at the hips
    fig, axes = plt.subplots(2, 1, figsize=(12, 5), dpi=90, sharex=True)
    for ax, (hand, side) in zip(axes, (('RightHand', 'right'), ('LeftHand', 'left'))):
        j = JOINT_NAMES.index(hand)
        for r, motion in enumerate(motions):
            ax.plot(np.array(frames) * FRAME_PERIOD,
                    [(motion[k][j, 2] - motion[k][base, 2]) * 100 for k in frames],
                    label=f'repetition {r + 1}', lw=1.5)
        ax.set_ylabel(f'{side} hand above\nthe spine base (cm)')
        ax.grid(alpha=0.3)
    axes[0].legend()
    axes[1].set_xlabel('time since the repetition started (s, audio clock)')
    distance = repetition_distance_cm(motions)
    fig.suptitle(f'the same speech twice ({result["model"].description}): mean joint distance '
                 + ('n/a' if distance is None else f'{distance:.1f} cm'))
    fig.tight_layout()
    path = out / 'repeat.png'
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_joints(result: dict, out: Path) -> Path:
    plt = pyplot()

    log, robot = result['log'], result['robot']
    t0 = result['start_wall']
    pt = np.array([t - t0 for t, _ in log['prosody']])
    f0 = np.array([m.f0 for _, m in log['prosody']])
    db = np.array([m.intensity for _, m in log['prosody']])
    jt = np.array([t - t0 for t, _ in log['joints']])
    q = np.array([m.position for _, m in log['joints']])
    fig, axes = plt.subplots(3, 1, figsize=(13.5, 8), dpi=90, sharex=True)
    axes[0].plot(pt, np.where(f0 > 0, f0, np.nan), color='tab:purple')
    axes[0].set_ylabel('f0 (Hz)')
    axes[1].plot(pt, db, color='tab:orange')
    axes[1].set_ylabel('intensity (dB)')
    for i, name in enumerate(robot.joint_names):
        axes[2].plot(jt, q[:, i], label=name, lw=1)
    axes[2].set_ylabel('joint angle (rad)')
    axes[2].set_xlabel('time since the speech started (s, arrival of messages)')
    axes[2].legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.005, 1.0), frameon=False)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f'{robot.name}: joint angles against prosody')
    fig.tight_layout()
    path = out / 'joints.png'
    fig.savefig(path)
    plt.close(fig)
    return path


def render_video(result: dict, out: Path) -> Path:
    """The generated skeleton (SkeletonFrame) beside the simulated robot (joint states), in 3-D."""
    log, t0 = result['log'], result['start_wall']
    skeleton = (np.array([t - t0 for t, _ in log['skeleton']]),
                np.array([[(p.x, p.y, p.z) for p in m.positions] for _, m in log['skeleton']]))
    joints = (np.array([t - t0 for t, _ in log['joints']]), np.array([m.position for _, m in log['joints']]))
    from cospeech_ros_sim.video import write_video

    title = f"cospeech-demo: {result['model'].description}"
    return write_video(out / 'demo.mp4', result['wav'], result['audio'].duration + 2.0, skeleton, joints,
                       result['robot'], title)


def build_parser():
    p = parser('cospeech-demo', __doc__, EXAMPLES)
    p.add_argument('-o', '--output', default='out/demo', type=output_folder,
                   help='folder for the video, figures, bag and summary (created)')
    p.add_argument('--wav', type=input_file, help='speech to use (default: an espeak-ng sentence)')
    p.add_argument('--model', default='', help='model bundle, or a shipped one: default (the '
                   'stochastic CGAN) or baseline (deterministic)')
    p.add_argument('--realtime', type=float, default=1.0,
                   help='speed of the audio stream (2 = twice real time)')
    p.add_argument('--repeat', type=int, default=2,
                   help='how many times the utterance is spoken (a stochastic model moves '
                        'differently each time)')
    return p


def check_inputs(wav: str | None, model: str) -> None:
    """The speech and the model, read before the output folder is made and the nodes start."""
    from cospeech_ros.features.audio import AudioFormatError, read_wav
    from cospeech_ros.model.bundle import BundleError
    from cospeech_ros.model.generate import load_model

    try:
        if wav:
            read_wav(wav)
        load_model(model or None)
    except (AudioFormatError, BundleError, ValueError) as err:
        fail(str(err))


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.repeat < 1 or args.realtime <= 0:
        fail('--repeat must be >= 1 and --realtime > 0')
    check_inputs(args.wav, args.model)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    result = run(out, args.wav, args.model, args.realtime, args.repeat)
    summary = summarise(result, out)
    plot_joints(result, out)
    if args.repeat > 1:
        plot_repetitions(result, out)
    render_video(result, out)
    print(json.dumps(summary, indent=1))
    print(f'look at {out}/demo.mp4, {out}/joints.png; the bag is {out}/bag')
    print(summary['verdict'])


if __name__ == '__main__':
    main()
