from setuptools import find_packages, setup

package_name = 'cospeech_ros_training'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'cospeech_ros_training': ['motion/maps/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest for a Python package that names it as a test dependency
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='cospeech_ros maintainers',
    maintainer_email='cospeech-ros@users.noreply.github.com',
    description='Training, evaluation and the synthetic benchmark of the cospeech_ros models (PyTorch).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cospeech-prepare = cospeech_ros_training.cli.prepare:main',
            'cospeech-train = cospeech_ros_training.cli.train:main',
            'cospeech-select = cospeech_ros_training.cli.select:main',
            'cospeech-evaluate = cospeech_ros_training.cli.evaluate:main',
            'cospeech-synth-corpus = cospeech_ros_training.cli.synth_corpus:main',
            'cospeech-import-authors-model = cospeech_ros_training.cli.import_authors_model:main',
        ],
    },
)
