"""cospeech-say: text in, the robot's speech and its gestures out, in sync, and how well in sync.

Starts the pipeline with the simulated arm and speech_node (cospeech-bringup --sim-arm --speech,
as a process), says each sentence through the Say action as a dialogue manager would, and leaves
in the output folder:

    params.yaml                 the pipeline's parameters (the package's YAML, latency and folder set)
    pipeline.log                what the nodes logged
    speech/utterance-NNNN.wav   the robot's speech as played, and .json: when each block played
    say.mp4                     the skeleton (at the time each pose plays) beside the simulated
                                arm (its joint states), with the sound as it was played
    speech_and_motion.png       the sound and the joint angles on one time axis, words marked
    summary.json                per sentence: words, |offset| p50 / p95 / max between each word's
                                sound and the motion generated from it, and the Say results; the
                                trajectories' limit violations (counted from outside the nodes),
                                refused, late and unsent ones, and the verdict

It ends with one line: OK, or DEGRADED and why (a run on a computer too busy for it).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cospeech_ros.cli.common import fail, output_folder, parser

EXAMPLES = '''\
  cospeech-say                                       # the demo sentence, out/say
  cospeech-say "Nice to meet you." "How are you today?" -o out/hello
  cospeech-say --latency 1.0 "A longer wait before the sound, for a slower computer."
'''

TEXT = ('Hello! I am a robot. When I speak, my arms move with the rhythm of my voice: a little '
        'higher when my pitch goes up, and bigger when I speak louder.')


def run(out: Path, sentences: list[str], latency: float | None, robot: str,
        interrupt_after: float | None = None, gestures: str = 'utterance') -> dict:
    import rclpy
    import yaml
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from cospeech_ros.launch_description import default_params_file
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros.ros.stamps import to_ns
    from cospeech_ros.ros.watch import PipelineWatch
    from cospeech_ros.speech.playout import SPEECH_LATENCY
    from cospeech_ros_msgs.action import Say
    from cospeech_ros_msgs.msg import SkeletonFrame

    speech_dir = out / 'speech'
    for old in speech_dir.glob('utterance-*'):
        old.unlink()
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    params = yaml.safe_load(default_params_file().read_text())
    params['speech_node']['ros__parameters']['wav_folder'] = str(speech_dir.resolve())
    params['speech_node']['ros__parameters']['gestures'] = gestures
    params['gesture_node']['ros__parameters']['latency'] = SPEECH_LATENCY if latency is None else latency
    (out / 'params.yaml').write_text(yaml.safe_dump(params))
    command = ['cospeech-bringup', '--sim-arm', '--speech', '--robot', robot,
               '--params', str(out / 'params.yaml')]
    log = (out / 'pipeline.log').open('w')      # a file: an undrained pipe would stall the nodes
    pipeline = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('cospeech_say')
    skeleton, joints = [], []
    node.create_subscription(SkeletonFrame, '/skeleton', lambda m: skeleton.append(
        (to_ns(m.header.stamp), to_ns(m.audio_stamp), [(p.x, p.y, p.z) for p in m.positions])), 1000)
    node.create_subscription(JointState, '/joint_states', lambda m: joints.append(
        (to_ns(m.header.stamp), list(m.position))), 1000)
    rest = RobotConfig.load(robot).rest
    trajectories = []       # (received ns, whether it ends at rest: a glide to rest does)
    node.create_subscription(JointTrajectory, f'/{RobotConfig.load(robot).controller}/joint_trajectory',
                             lambda m: trajectories.append((node.get_clock().now().nanoseconds, bool(
                                 np.abs(np.array(m.points[-1].positions) - rest).max() <= 1e-3))), 1000)
    watch = PipelineWatch(node, RobotConfig.load(robot))
    client = ActionClient(node, Say, '/skill/say')
    results, barge_ins = [], []
    try:
        if not client.wait_for_server(timeout_sec=60):
            raise SystemExit(f'cospeech-say: the pipeline did not start; its log, {out}/pipeline.log:\n'
                             f'{(out / "pipeline.log").read_text()[-3000:]}')
        end = time.monotonic() + 2.0          # let the arm settle and the latency arrive
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        pending = None
        for text in sentences:
            if pending is not None and interrupt_after:
                end = time.monotonic() + interrupt_after
                while time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.01)
                barge_ins.append(node.get_clock().now().nanoseconds)
            asked = node.get_clock().now().nanoseconds
            goal = client.send_goal_async(Say.Goal(text=text))
            rclpy.spin_until_future_complete(node, goal, timeout_sec=10)
            if pending is not None:
                results.append(finish(node, pending))
            pending = (text, goal.result().get_result_async(), asked)
            if not interrupt_after:
                results.append(finish(node, pending))
                pending = None
        if pending is not None:
            results.append(finish(node, pending))
        end = time.monotonic() + 2.0          # the last words' motion, the glide to rest, and
        while time.monotonic() < end:         # the nodes' diagnostics after them
            rclpy.spin_once(node, timeout_sec=0.05)
        pipeline_summary = watch.summary()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        pipeline.send_signal(signal.SIGINT)
        try:
            pipeline.wait(20)
        except subprocess.TimeoutExpired:
            pipeline.kill()
        log.close()
    return {'results': results, 'skeleton': skeleton, 'joints': joints, 'speech_dir': speech_dir,
            'barge_ins': barge_ins, 'trajectories': trajectories, 'robot': robot,
            'pipeline': pipeline_summary}


def finish(node, pending) -> dict:
    import rclpy

    from cospeech_ros.ros.stamps import to_ns

    text, result, asked = pending
    rclpy.spin_until_future_complete(node, result, timeout_sec=120)
    r = result.result().result
    started = to_ns(r.started)
    return {'text': text, 'error_code': r.error_code, 'error_msg': r.error_msg,
            'played_seconds': round(r.played_seconds, 3), 'total_seconds': round(r.total_seconds, 3),
            'first_sound_after_goal_ms': round((started - asked) / 1e6, 1) if started else None}


def barge_in_delays(run_result: dict) -> list[dict]:
    """Per interruption: ms from the new goal to the old sound's end and to the glide to rest.

    The glide is the first trajectory after the new goal that ends at rest (gesture_node's answer
    to speech_node's stop; the stream's trajectories end in a stop wherever their motion is).
    """
    records = [json.loads(p.read_text()) for p in sorted(run_result['speech_dir'].glob('utterance-*.json'))]
    out = []
    for sent, record in zip(run_result['barge_ins'], records):
        after = [t for t, at_rest in run_result['trajectories'] if t > sent and at_rest]
        # the end of the last block played: its time plus its length
        block = record['played'][1][0] - record['played'][0][0] if len(record['played']) > 1 else 0
        last = record['played'][-1][1] + round(block * 1e9 / record['sample_rate']) \
            if record['played'] else None
        out.append({'sound_ms': round((last - sent) / 1e6, 1) if last else None,
                    'motion_ms': round((after[0] - sent) / 1e6, 1) if after else None})
    return out


def summarise(run_result: dict, out: Path, barge_in: bool = False) -> dict:
    from cospeech_ros.ros.watch import verdict
    from cospeech_ros.speech.sync import offset_summary, word_offsets

    sentences, everything = [], []
    records = sorted(run_result['speech_dir'].glob('utterance-*.json'))
    for said, path in zip(run_result['results'], records):
        offsets = word_offsets(json.loads(path.read_text()), [s[:2] for s in run_result['skeleton']])
        everything += offsets
        sentences.append({**said, 'wav': str(path.with_suffix('.wav')), **offset_summary(offsets),
                          'offsets_ms': [[o.word, round(o.offset_s * 1e3, 1)] for o in offsets]})
    words = offset_summary(everything)
    # (interrupted sentences have their last words' gestures stopped: judge the limits only)
    ok, line = verdict(run_result['pipeline'], None if barge_in else words)
    summary = {'verdict': line, 'ok': ok, 'all_words': words, 'sentences': sentences,
               'barge_ins': barge_in_delays(run_result), 'pipeline': run_result['pipeline']}
    (out / 'summary.json').write_text(json.dumps(summary, indent=1))
    return summary


def as_played(records: list[tuple[dict, object]], t0: int, duration: float) -> np.ndarray:
    """The sound on one timeline from ROS time t0: every block where (when) it was played.

    An utterance's WAV holds its played blocks one after the other, so block k starts at its
    first sample there.
    """
    rate = records[0][1].sample_rate
    timeline = np.zeros(round(duration * rate))
    for record, audio in records:
        ends = [first for first, _ in record['played'][1:]] + [record['played_samples']]
        for (first, at), end in zip(record['played'], ends):
            start = round((at - t0) * rate / 1e9)
            block = audio.samples[first:end][:max(0, len(timeline) - start)]
            timeline[start:start + len(block)] = block
    return timeline


def video(run_result: dict, out: Path) -> Path | None:
    """say.mp4: skeleton and arm on the ROS clock, with the sound as played."""
    from cospeech_ros.features.audio import Audio, read_wav, write_wav
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros_sim.video import write_video

    paths = sorted(run_result['speech_dir'].glob('utterance-*.json'))
    records = [(json.loads(p.read_text()), read_wav(p.with_suffix('.wav'))) for p in paths]
    records = [(r, a) for r, a in records if r['played']]
    if not records or not run_result['joints'] or not run_result['skeleton']:
        return None
    t0 = records[0][0]['played'][0][1]
    jt = (np.array([t for t, _ in run_result['joints']]) - t0) / 1e9
    duration = float(jt.max())
    wav = out / 'speech_as_played.wav'
    write_wav(wav, Audio(as_played(records, t0, duration), records[0][1].sample_rate))
    skeleton = sorted(run_result['skeleton'])
    sk_t = (np.array([s for s, _, _ in skeleton]) - t0) / 1e9
    sk = np.array([p for _, _, p in skeleton])
    q = np.array([q for _, q in run_result['joints']])
    return write_video(out / 'say.mp4', wav, duration, (sk_t, sk), (jt, q),
                       RobotConfig.load(run_result['robot']),
                       "cospeech-say: the robot's speech and its gestures")


def plot(run_result: dict, out: Path) -> Path | None:
    from cospeech_ros.features.audio import read_wav
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros_sim.plotting import pyplot

    records = sorted(run_result['speech_dir'].glob('utterance-*.json'))
    if not records or not run_result['joints']:
        return None
    plt = pyplot()
    t0 = json.loads(records[0].read_text())['played'][0][1]
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), dpi=90, sharex=True)
    for path in records:
        record = json.loads(path.read_text())
        if not record['played']:
            continue
        audio = read_wav(path.with_suffix('.wav'))
        start = (record['played'][0][1] - t0) / 1e9
        axes[0].plot(start + np.arange(len(audio.samples)) / audio.sample_rate, audio.samples, lw=0.4,
                     color='tab:blue')
        for text, word_start, _ in record['words']:
            for ax in axes:
                ax.axvline(start + word_start, color='0.7', lw=0.6)
            axes[0].text(start + word_start, 0.9, text, fontsize=7, rotation=45)
    jt = (np.array([t for t, _ in run_result['joints']]) - t0) / 1e9
    q = np.array([p for _, p in run_result['joints']])
    names = RobotConfig.load(run_result['robot']).joint_names
    for i, name in enumerate(names):
        axes[1].plot(jt, q[:, i], lw=1, label=name)
    axes[1].legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.005, 1.0), frameon=False)
    axes[0].set_ylabel('speech as played')
    axes[1].set_ylabel('joint angles (rad)')
    axes[1].set_xlabel('s since the first sound (ROS time; grey: word onsets)')
    axes[1].set_xlim(-0.5, max(jt.max(), 1.0))
    fig.tight_layout()
    path = out / 'speech_and_motion.png'
    fig.savefig(path)
    plt.close(fig)
    return path


def build_parser():
    p = parser('cospeech-say', __doc__, EXAMPLES)
    p.add_argument('sentences', nargs='*', help='what to say (default: the demo sentence)')
    p.add_argument('-o', '--output', default='out/say', type=output_folder,
                   help='folder for the speech, video, figure and summary (created)')
    p.add_argument('--gestures', choices=('utterance', 'stream'), default='utterance',
                   help="speech_node's gestures: each utterance's generated whole before it plays, or "
                        'streamed as it plays (gesture_node held to --latency)')
    p.add_argument('--latency', type=float,
                   help="gesture_node's latency in s for --gestures stream (default 0.8, as speech:=true)")
    p.add_argument('--robot', default='sim', help='robot config: sim, nao, pepper or a YAML file')
    p.add_argument('--interrupt-after', type=float, metavar='S',
                   help='barge-in: send each next sentence S seconds into the one playing')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.latency is not None and args.latency <= 0:
        fail('--latency must be > 0')
    try:
        from cospeech_ros.retarget.robot import RobotConfig

        RobotConfig.load(args.robot)
    except ValueError as err:
        fail(str(err))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    result = run(out, args.sentences or [TEXT], args.latency, args.robot, args.interrupt_after,
                 args.gestures)
    summary = summarise(result, out, bool(args.interrupt_after))
    plot(result, out)
    video(result, out)
    print(json.dumps(summary['all_words'], indent=1))
    failed = [s for s in summary['sentences'] if s['error_code'] and not args.interrupt_after]
    print(f'look at {out}/say.mp4, {out}/speech_and_motion.png and {out}/speech/; per word: '
          f'{out}/summary.json')
    print(summary['verdict'])
    if failed or len(summary['sentences']) < len(args.sentences or [TEXT]):
        sys.exit(f'cospeech-say: {len(failed)} sentence(s) failed: {failed}')


if __name__ == '__main__':
    main()
