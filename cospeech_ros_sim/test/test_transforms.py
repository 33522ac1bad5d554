"""The robot's link transforms from its URDF (robot_state_publisher's job) against yourdfpy."""

from __future__ import annotations

import io

import numpy as np
import pytest
from cospeech_ros_sim.transforms import RobotModel
from yourdfpy import URDF

from cospeech_ros.retarget.robot import ROBOTS_DIR, RobotConfig
from cospeech_ros.retarget.urdf import urdf_for

# every joint type, tilted origins and an unnormalised revolute axis (KDL, and so
# robot_state_publisher, normalises axes)
EVERY_KIND = """<robot name="kinds">
  <link name="base"/><link name="mast"/><link name="slider"/><link name="wheel"/><link name="tip"/>
  <joint name="mount" type="fixed"><parent link="base"/><child link="mast"/>
    <origin xyz="0.1 0 0.5" rpy="0.3 -0.2 1.0"/></joint>
  <joint name="lift" type="prismatic"><parent link="mast"/><child link="slider"/>
    <origin xyz="0 0.2 0" rpy="0 0.5 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="1" velocity="1" effort="1"/></joint>
  <joint name="spin" type="continuous"><parent link="slider"/><child link="wheel"/>
    <origin xyz="0.05 0 0" rpy="1.57 0 0"/><axis xyz="1 1 0"/></joint>
  <joint name="bend" type="revolute"><parent link="wheel"/><child link="tip"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
</robot>
"""


def urdfs() -> dict[str, str]:
    found = {'sim': urdf_for(RobotConfig.load('sim')), 'every_kind': EVERY_KIND}
    found |= {p.stem: p.read_text() for p in sorted(ROBOTS_DIR.glob('*.urdf'))}
    assert {'nao', 'pepper'} <= set(found)
    return found


@pytest.mark.parametrize('name', sorted(urdfs()))
def test_every_link_is_where_yourdfpy_puts_it(name):
    text = urdfs()[name]
    model = RobotModel(text)
    reference = URDF.load(io.StringIO(text), load_meshes=False, build_scene_graph=True)
    assert model.root == reference.base_link
    rng = np.random.default_rng(0)
    for _ in range(20):
        positions = {j.name: float(rng.uniform(-1.5, 1.5)) for j in model.moving}
        reference.update_cfg({k: v for k, v in positions.items() if k in reference.actuated_joint_names})
        got = model.link_positions(positions)
        assert set(got) == set(reference.link_map)
        for link, position in got.items():
            np.testing.assert_allclose(position, reference.get_transform(link, reference.base_link)[:3, 3],
                                       atol=1e-9, err_msg=f'{name}: {link}')


def test_fixed_joints_are_static_and_the_others_move():
    model = RobotModel(EVERY_KIND)
    assert [t.child for t in model.static_transforms()] == ['mast']
    assert [t.child for t in model.moving_transforms({})] == ['slider', 'wheel', 'tip']
    still, lifted = model.link_positions({}), model.link_positions({'lift': 0.4})
    np.testing.assert_allclose(still['mast'], lifted['mast'])
    assert np.linalg.norm(lifted['slider'] - still['slider']) == pytest.approx(0.4)


@pytest.mark.parametrize(('text', 'says'), [
    ('<robot', 'not valid XML'),
    ('<sdf version="1.6"/>', 'not a URDF'),
    ('<robot name="two"><link name="a"/><link name="b"/><link name="c"/>'
     '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>'
     '<joint name="k" type="fixed"><parent link="c"/><child link="b"/></joint></robot>', 'not one tree'),
])
def test_a_broken_description_is_a_clear_error(text, says):
    with pytest.raises(ValueError, match=says):
        RobotModel(text)
