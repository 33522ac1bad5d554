from glob import glob

from setuptools import find_packages, setup

package_name = 'cospeech_ros_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest for a Python package that names it as a test dependency
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='cospeech_ros maintainers',
    maintainer_email='cospeech-ros@users.noreply.github.com',
    description='cospeech_ros without a robot: the simulated arm, RViz, videos, figures and the demos.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cospeech-demo = cospeech_ros_sim.demo:main',
            'cospeech-say = cospeech_ros_sim.say:main',
            'sim_arm_node = cospeech_ros_sim.sim_arm_node:main',
            'live_view_node = cospeech_ros_sim.live_view_node:main',
        ],
    },
)
