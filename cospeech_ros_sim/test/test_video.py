"""The demo video draws whichever robot the run used from its own URDF, moving as its joint states say."""

from __future__ import annotations

import io
import shutil
import subprocess
import wave

import numpy as np
import pytest
from cospeech_ros_sim.video import drawn_body, robot_segments, write_video
from yourdfpy import URDF

from cospeech_ros.retarget.robot import ROBOTS_DIR, RobotConfig
from cospeech_ros.retarget.urdf import robot_description

ROBOTS = ['sim', 'nao', 'pepper']


def states(robot: RobotConfig, n: int, seed: int = 0) -> np.ndarray:
    lower = np.array([j.lower for j in robot.joints])
    upper = np.array([j.upper for j in robot.joints])
    return np.random.default_rng(seed).uniform(lower, upper, (n, len(lower)))


@pytest.mark.parametrize('name', ROBOTS)
def test_each_robot_is_drawn_from_its_own_urdf(name):
    robot = RobotConfig.load(name)
    model, label, angles_of = drawn_body(robot)
    assert label == name
    assert {j.name for j in model.moving} >= set(robot.joint_names)
    assert angles_of(robot.rest) == dict(zip(robot.joint_names, robot.rest))


@pytest.mark.parametrize('name', ROBOTS)
def test_the_cylinders_end_where_yourdfpy_puts_them(name):
    robot = RobotConfig.load(name)
    text = robot_description(robot)
    model, _, angles_of = drawn_body(robot)
    reference = URDF.load(io.StringIO(text), load_meshes=False, build_scene_graph=True)
    cylinders = [(link, visual) for link, entry in reference.link_map.items()
                 for visual in entry.visuals
                 if visual.geometry.cylinder is not None]
    assert len(cylinders) >= 6       # torso, head, two upper arms, two forearms
    for q in states(robot, 5):
        positions = angles_of(q)
        reference.update_cfg(positions)
        segments = robot_segments(model, positions)
        assert len(segments) == len(cylinders)
        for (start, end, radius), (link, visual) in zip(segments, cylinders):
            pose = reference.get_transform(link, reference.base_link) @ visual.origin
            half = visual.geometry.cylinder.length / 2
            np.testing.assert_allclose(start, (pose @ [0, 0, -half, 1])[:3], atol=1e-9)
            np.testing.assert_allclose(end, (pose @ [0, 0, half, 1])[:3], atol=1e-9)
            assert radius == pytest.approx(visual.geometry.cylinder.radius)


def test_a_config_off_the_canonical_chain_without_a_urdf_is_drawn_on_the_simulated_body(tmp_path):
    config = tmp_path / 'my_nao.yaml'
    shutil.copy(ROBOTS_DIR / 'nao.yaml', config)
    robot = RobotConfig.load(str(config))
    with pytest.raises(ValueError, match=r'my_nao\.urdf'):
        robot_description(robot)
    _, label, angles_of = drawn_body(robot)
    assert 'simulated body' in label
    assert set(angles_of(robot.rest)) == {j.angle for j in robot.joints}


def test_a_urdf_beside_a_config_must_have_its_joints(tmp_path):
    config = tmp_path / 'my_nao.yaml'
    shutil.copy(ROBOTS_DIR / 'nao.yaml', config)
    renamed = (ROBOTS_DIR / 'nao.urdf').read_text().replace('LElbowRoll', 'LElbowTurn')
    config.with_suffix('.urdf').write_text(renamed)
    with pytest.raises(ValueError, match='no joint LElbowRoll'):
        robot_description(RobotConfig.load(str(config)))
    config.with_suffix('.urdf').write_text((ROBOTS_DIR / 'nao.urdf').read_text())
    assert robot_description(RobotConfig.load(str(config))) == (ROBOTS_DIR / 'nao.urdf').read_text()


def frame(path, t: float) -> np.ndarray:
    raw = subprocess.run(['ffmpeg', '-loglevel', 'error', '-ss', f'{t}', '-i', str(path), '-frames:v', '1',
                          '-f', 'rawvideo', '-pix_fmt', 'gray', '-'], capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8).reshape(720, 1280)


def test_a_nao_video_shows_its_arms_moving(tmp_path):
    robot = RobotConfig.load('nao')
    sample_rate, duration = 16000, 2.0
    with wave.open(str(tmp_path / 'speech.wav'), 'wb') as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sample_rate)
        t = np.arange(int(sample_rate * duration)) / sample_rate
        w.writeframes((8000 * np.sin(2 * np.pi * 200 * t)).astype('<i2').tobytes())
    times = np.arange(0, duration, 0.05)
    # still at rest for the first second, then a raised pose
    q = np.where((times < 1.0)[:, None], robot.rest, states(robot, 1, seed=3)[0])
    skeleton = (times, np.zeros((len(times), 11, 3)) + np.linspace(0, 0.5, 11)[:, None])
    path = write_video(tmp_path / 'nao.mp4', tmp_path / 'speech.wav', duration, skeleton, (times, q), robot)
    probe = subprocess.run(['ffprobe', '-v', 'error', '-count_frames', '-show_entries',
                            'stream=codec_type,nb_read_frames', '-of', 'csv=p=0', str(path)],
                           capture_output=True, text=True, check=True).stdout.split()
    assert probe[0] == 'video,40' and probe[1].startswith('audio')
    robot_half = slice(80, 540), slice(640, 1280)
    still = [frame(path, t)[robot_half] for t in (0.3, 0.8)]
    moved = frame(path, 1.5)[robot_half]
    assert (still[0] < 160).sum() > 2000          # the robot is drawn
    assert np.abs(still[0].astype(int) - still[1]).max() < 40
    assert (np.abs(moved.astype(int) - still[0]) > 60).sum() > 1000
