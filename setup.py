"""ament_python package dmv_sched: installs the node executables to lib/dmv_sched."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'dmv_sched'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={package_name: ['data/*.tar.xz', 'data/*.md', 'models/*.onnx', 'models/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE', 'CHANGELOG.rst']),
        (
            'share/' + package_name + '/config',
            glob('config/*.yaml')
            + glob('config/*.xml')
            + glob('config/*.rviz')
            + glob('config/*.json'),
        ),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/models', glob('dmv_sched/models/*')),
    ],
    # ROS convention: run dependencies come from package.xml (rosdep) or
    # requirements/*.txt (pip); the extras below are for pip users.
    install_requires=['setuptools'],
    extras_require={
        'runtime': ['numpy', 'scipy', 'onnxruntime', 'rosbags', 'tqdm', 'PyYAML'],
        'train': ['scikit-learn', 'skl2onnx', 'onnx', 'matplotlib'],
        'test': ['pytest', 'hypothesis'],
    },
    zip_safe=True,
    maintainer='Dmvsched maintainers',
    maintainer_email='maintainers@users.noreply.dmvsched.example',
    description='Learning-based measurement scheduling for loosely-coupled cooperative '
    'localization (DMV) with ROS 2 agents, a UTIAS bag player and an offline engine.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'dmv-sched = dmv_sched.cli:main',
            'agent = dmv_sched.ros.executables:agent',
            'bag_player = dmv_sched.ros.executables:bag_player',
            'evaluator = dmv_sched.ros.executables:evaluator',
        ],
    },
)
