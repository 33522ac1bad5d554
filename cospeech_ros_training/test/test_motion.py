"""BVH reading, forward kinematics, joint maps, frame rates and the skeleton."""

from __future__ import annotations

import numpy as np
import pytest
from cospeech_ros_training.motion.bvh import (
    BvhError,
    authors_frame_rule,
    forward_kinematics,
    read_bvh,
    resample,
    write_bvh,
)
from cospeech_ros_training.motion.joint_maps import JointMap, builtin_maps, bvh_to_poses, resolve_map
from inputs import shared_path
from motion_inputs import same_rotations_in_order, smooth_motion, upper_body_joints

from cospeech_ros.motion.skeleton import (
    BONES,
    HIPS_POSITION_CM,
    JOINT_NAMES,
    bone_lengths,
    to_rep103_metres,
)


@pytest.mark.parametrize(('name', 'frames'), [('takeuchi_24fps', 80), ('takeuchi_100fps', 40)])
def test_fk_and_frame_rule_match_the_authors_code(name, frames):
    bvh_path = shared_path('reference', 'fk', f'{name}.bvh')
    expected = np.load(bvh_path.with_suffix('.positions.npy'))
    bvh = read_bvh(bvh_path)
    assert bvh.header_consistent and not bvh.warnings
    assert resolve_map(bvh).name == 'takeuchi'
    poses = bvh_to_poses(bvh)
    assert poses.shape == expected.shape == (frames, 33)
    np.testing.assert_allclose(poses, expected, rtol=0, atol=1e-3)


def test_beat_header_mismatch_is_detected_and_the_true_rate_can_be_given():
    path = shared_path('data', 'beat_2_scott_0_1_1', '2_scott_0_1_1.bvh')
    bvh = read_bvh(path)
    assert not bvh.header_consistent
    assert bvh.header_frames == 7669 and len(bvh.motion) == 957
    assert '7669 frames' in bvh.warnings[0] and 'about 15 fps' in bvh.warnings[0]
    bvh = read_bvh(path, fps=15)
    assert len(bvh.joints) >= 75
    jm = resolve_map(bvh)
    assert jm.name == 'beat'
    poses = bvh_to_poses(bvh, jm)
    assert len(poses) == 1276          # 957 rows at 15 fps -> 63.8 s at 20 fps
    joints = poses.reshape(-1, 11, 3)
    left, right = JOINT_NAMES.index('LeftArm'), JOINT_NAMES.index('RightArm')
    # the canonical frame: left is -x, the head is above the spine, the hands in front (-z)
    assert joints[:, left, 0].mean() < 0 < joints[:, right, 0].mean()
    assert np.all(joints[:, JOINT_NAMES.index('Head'), 1] > joints[:, 0, 1])
    assert joints[:, JOINT_NAMES.index('RightHand'), 2].mean() < joints[:, 0, 2].mean()
    # upper arms and forearms are single BVH bones: rotation resampling keeps them rigid
    arm_bones = [i for i, (a, b) in enumerate(BONES) if 'Arm' in JOINT_NAMES[a]]
    lengths = bone_lengths(poses)[:, arm_bones]
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-6)


@pytest.mark.parametrize('order', ['ZXY', 'XYZ', 'YZX', 'ZYX'])
@pytest.mark.parametrize('six', [True, False])
def test_fk_is_independent_of_channel_order_and_count(tmp_path, order, six):
    base = upper_body_joints('ZXY', six_channels=True)
    motion = smooth_motion(base, 48, 24, seed=1)
    reference = forward_kinematics_of(tmp_path / 'a.bvh', base, motion)
    other = upper_body_joints(order, six_channels=six)
    converted = same_rotations_in_order(motion, base, other)
    # the files hold angles to 1e-6 degrees
    np.testing.assert_allclose(forward_kinematics_of(tmp_path / 'b.bvh', other, converted),
                               reference, atol=1e-4)


def forward_kinematics_of(path, joints, motion):
    write_bvh(path, joints, motion, 1 / 24)
    return forward_kinematics(read_bvh(path))


def test_fk_matches_a_hand_computed_chain(tmp_path):
    joints = upper_body_joints()
    motion = np.zeros((1, sum(len(j.channels) for j in joints)))
    spine1 = next(j for j in joints if j.name == 'Spine1')
    # rotate Spine1 by +90 degrees about z (its first channel after the 3 positions, ZXY order)
    motion[0, spine1.channel_start + 3] = 90.0
    write_bvh(tmp_path / 'c.bvh', joints, motion, 0.05)
    bvh = read_bvh(tmp_path / 'c.bvh')
    pos = forward_kinematics(bvh)[0]
    spine1_pos = pos[bvh.index('Spine1')]
    np.testing.assert_allclose(spine1_pos, [0, 60 + 5 + 12, 0])
    # Neck offset (0, 12, -1) rotated 90 degrees about z -> (-12, 0, -1)
    np.testing.assert_allclose(pos[bvh.index('Neck')] - spine1_pos, [-12, 0, -1], atol=1e-9)
    assert bvh.index('Head/End') == 5


def test_authors_frame_rule_and_resampling():
    frames = np.arange(96, dtype=float)[:, None]
    assert authors_frame_rule(frames, 0.0416667)[:6, 0].tolist() == [1, 2, 3, 4, 5, 7]
    assert len(authors_frame_rule(frames, 0.0416667)) == 80
    assert authors_frame_rule(frames, 0.01)[:3, 0].tolist() == [0, 5, 10]
    assert authors_frame_rule(frames, 1 / 30) is None
    t = np.arange(120) / 120
    slow = np.sin(2 * np.pi * 0.5 * t)[:, None]
    down = resample(slow, 120)
    assert len(down) == 20
    np.testing.assert_allclose(down[:, 0], np.sin(2 * np.pi * 0.5 * np.arange(20) / 20), atol=0.02)
    up = resample(np.sin(2 * np.pi * 0.3 * np.arange(30) / 15)[:, None], 15)
    assert len(up) == 40


def test_user_joint_map_from_yaml(tmp_path):
    spec = (tmp_path / 'my.yaml')
    joints = {j: j for j in JOINT_NAMES} | {'HeadEnd': 'Head/End'}
    lines = ['name: mine', 'units_to_cm: 100', 'axes: [[1,0,0],[0,1,0],[0,0,1]]', 'joints:']
    lines += [f'  {k}: {v}' for k, v in joints.items()]
    spec.write_text('\n'.join(lines))
    jm = JointMap.from_yaml(spec)
    assert jm.units_to_cm == 100
    write_bvh(tmp_path / 'm.bvh', upper_body_joints(), smooth_motion(upper_body_joints(), 30, 30),
              1 / 30)
    bvh = read_bvh(tmp_path / 'm.bvh')
    poses_cm = bvh_to_poses(bvh, resolve_map(bvh, 'takeuchi'))
    poses_scaled = bvh_to_poses(bvh, resolve_map(bvh, str(spec)))
    np.testing.assert_allclose(poses_scaled.reshape(-1, 11, 3) - HIPS_POSITION_CM,
                               100 * (poses_cm.reshape(-1, 11, 3) - HIPS_POSITION_CM), atol=1e-6)
    spec.write_text('name: broken\njoints: {Spine: Spine}\n')
    with pytest.raises(ValueError, match='lacks model joints'):
        JointMap.from_yaml(spec)


def test_builtin_maps_cover_the_named_corpora():
    maps = builtin_maps()
    assert {'takeuchi', 'beat', 'zeroeggs'} <= set(maps)
    assert maps['beat'].joints['Spine1'] == 'Spine3'


def test_bad_bvh_files_are_reported(tmp_path):
    cases = {
        'empty.bvh': '',
        'nohier.bvh': 'MOTION\nFrames: 1\nFrame Time: 0.1\n0\n',
        'truncated.bvh': 'HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation '
                         'Yrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0\n',
        'badchan.bvh': 'HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}\nMOTION\n'
                       'Frames: 1\nFrame Time: 0.1\n0\n',
        'nan.bvh': 'HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\nMOTION\n'
                   'Frames: 1\nFrame Time: 0.1\nnan\n',
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(BvhError, match=name):
            read_bvh(tmp_path / name)
    with pytest.raises(BvhError, match='cannot read'):
        read_bvh(tmp_path / 'missing.bvh')
    write_bvh(tmp_path / 'tiny.bvh', upper_body_joints()[:3], np.zeros((2, 18)), 0.1)
    with pytest.raises(BvhError, match='no built-in joint map fits'):
        resolve_map(read_bvh(tmp_path / 'tiny.bvh'))


def test_skeleton_layout_and_ros_frame():
    assert len(JOINT_NAMES) == 11 and len(BONES) == 10
    pose = np.tile(HIPS_POSITION_CM, 11).astype(float)
    pose[3 * JOINT_NAMES.index('Head') + 1] += 40       # 40 cm above the hips
    pose[3 * JOINT_NAMES.index('LeftHand')] -= 30       # canonical left = -x
    pose[3 * JOINT_NAMES.index('RightHand') + 2] -= 20  # canonical forward = -z
    m = to_rep103_metres(pose)
    np.testing.assert_allclose(m[JOINT_NAMES.index('Head')], [0, 0, 0.4])
    np.testing.assert_allclose(m[JOINT_NAMES.index('LeftHand')], [0, 0.3, 0])
    np.testing.assert_allclose(m[JOINT_NAMES.index('RightHand')], [0.2, 0, 0])
