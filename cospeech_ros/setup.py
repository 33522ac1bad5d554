from glob import glob

from setuptools import find_packages, setup

package_name = 'cospeech_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'cospeech_ros': ['models/*.safetensors', 'retarget/robots/*.yaml',
                                  'retarget/robots/*.urdf']},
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
    description='Co-speech gestures for social robots: the nodes, launch files and shipped models '
                '(NumPy inference; no PyTorch).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cospeech-features = cospeech_ros.cli.features:main',
            'cospeech-generate = cospeech_ros.cli.generate:main',
            'cospeech-bag = cospeech_ros.cli.bag:main',
            'cospeech-bringup = cospeech_ros.nodes.bringup:main',
            'prosody_node = cospeech_ros.nodes.prosody_node:main',
            'gesture_node = cospeech_ros.nodes.gesture_node:main',
            'naoqi_bridge_node = cospeech_ros.nodes.naoqi_bridge_node:main',
            'speech_node = cospeech_ros.nodes.speech_node:main',
            'lifecycle_manager = cospeech_ros.nodes.lifecycle_manager:main',
        ],
    },
)
