"""cospeech-bag: speech into a rosbag2 bag of AudioChunk messages, and replay without ros2 bag."""

from __future__ import annotations

import sys
import time

from cospeech_ros.cli.common import fail, input_file, input_folder, new_folder, parser, subparser

EXAMPLES = """\
  cospeech-bag record speech.wav -o speech_bag                 # 20 ms chunks of S16LE on /robot_speech
  cospeech-bag record speech.wav -o speech_bag --chunk 0.1 --start-stamp 0
  cospeech-bag play speech_bag                                 # real time, waits for a subscriber
  cospeech-bag play speech_bag --rate 4                        # four times faster
  ros2 bag play speech_bag                                     # the same bag on a ROS install
"""


def record(args) -> None:
    from cospeech_ros.features.audio import AudioFormatError, read_wav
    from cospeech_ros.ros.bag import write_audio_bag

    start_ns = None if args.start_stamp is None else round(args.start_stamp * 1e9)
    try:
        audio = read_wav(args.wav)
        count = write_audio_bag(audio, args.output, args.topic, args.chunk, start_ns, args.encoding,
                                args.frame_id)
    except (AudioFormatError, FileExistsError, FileNotFoundError, ValueError) as err:
        fail(str(err))
    print(f'{args.output}: {count} AudioChunk messages on {args.topic} '
          f'({audio.duration:.2f} s of {audio.sample_rate} Hz audio, {args.encoding})')


def play(args) -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from cospeech_ros.ros.bag import BagPlayer

    rclpy.init()
    node = rclpy.create_node('cospeech_bag_player')
    player = None
    try:
        player = BagPlayer(node, args.bag, args.rate, args.topics or None)
        for topic, type_name in player.skipped.items():
            print(f'not playing {topic}: {type_name} is not installed here', file=sys.stderr)
        if args.wait > 0 and not player.wait_for_subscribers(args.wait):
            print(f'no subscriber on every topic after {args.wait} s: playing anyway', file=sys.stderr)
        if args.delay > 0:
            time.sleep(args.delay)
        started = time.monotonic()
        sent = player.play(progress=not args.no_progress and sys.stderr.isatty())
        print(f'played {sent} messages in {time.monotonic() - started:.2f} s (rate {args.rate})')
    except (FileNotFoundError, ValueError) as err:
        fail(str(err))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if player is not None:
            player.close()
        node.destroy_node()
        rclpy.try_shutdown()


def build_parser():
    p = parser('cospeech-bag', 'Record speech into a rosbag2 bag (MCAP) of '
               'cospeech_ros_msgs/AudioChunk, or play a bag with rclpy where `ros2 bag play` is '
               'missing (the serialized messages as recorded, with their offered QoS).', EXAMPLES)
    sub = p.add_subparsers(dest='command', required=True, metavar='{record,play}',
                           help='record a WAV into a bag, or play a bag')
    r = subparser(sub, 'record', 'WAV -> a bag of AudioChunk messages')
    r.add_argument('wav', type=input_file, help='the speech (WAV, any rate and channels)')
    r.add_argument('-o', '--output', required=True, type=new_folder,
                   help='bag folder to create (must not exist)')
    r.add_argument('--topic', default='/robot_speech', help='topic of the AudioChunk messages')
    r.add_argument('--chunk', type=float, default=0.02, help='seconds of audio per message')
    r.add_argument('--encoding', default='S16LE', choices=['S16LE', 'S32LE', 'F32LE'],
                   help='sample format in the messages')
    r.add_argument('--start-stamp', type=float,
                   help='header stamp of the first chunk, seconds (default: now)')
    r.add_argument('--frame-id', default='', help="the messages' header.frame_id")
    r.set_defaults(run=record)
    q = subparser(sub, 'play', 'publish a bag with rclpy, as recorded')
    q.add_argument('bag', type=input_folder, help='bag folder (rosbag2)')
    q.add_argument('--rate', type=float, default=1.0, help='speed (2 = twice real time)')
    q.add_argument('--topics', nargs='*', help='only these topics (default: all)')
    q.add_argument('--wait', type=float, default=10.0,
                   help='seconds to wait for a subscriber on every topic before playing')
    q.add_argument('--delay', type=float, default=0.0, help='seconds to sleep before playing')
    q.add_argument('--no-progress', action='store_true', help='no progress bar')
    q.set_defaults(run=play)
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    args.run(args)


if __name__ == '__main__':
    main()
