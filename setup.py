from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

package_name = 'omp_backstepping'
HERE = Path(__file__).resolve().parent


def requirements(name):
    """Return the pinned requirements of the file ``name`` (its other lines: comments, -r)."""
    lines = (line.split('#')[0].strip()
             for line in (HERE / name).read_text(encoding='utf-8').splitlines())
    return [line for line in lines if line and not line.startswith('-')]


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['omp_*']),  # every layer and its subpackages
    package_data={'omp_ros': ['fastdds.xml']},  # the graph's DDS profile, read from its folder
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=requirements('requirements-robot.txt'),  # what the nodes need
    zip_safe=False,  # fastdds.xml is read as a file
    maintainer='omp_backstepping developers',
    maintainer_email='omp-backstepping@users.noreply.github.com',
    description='Backstepping path following for a three-omni-wheel mobile platform (ROS 2 Jazzy)',
    license='MIT',
    extras_require={
        'studies': requirements('requirements-studies.txt'),  # laws and tools beyond the nodes
        'test': requirements('requirements.txt'),  # the tests' tools (make test: all three)
    },
    entry_points={
        'console_scripts': [
            'omp-sim = omp_cli.sim:main',
            'omp-launch = omp_cli.launch:main',
            'omp-bag-info = omp_cli.bag_info:main',
            'omp-bag-repair = omp_cli.bag_repair:main',
            'omp-replay = omp_cli.replay:main',
            'omp-plot = omp_cli.plot:main',
            'omp-animate = omp_cli.animate:main',
            'omp-report = omp_cli.report:main',
            'omp-track = omp_cli.track:main',
            'omp-compare = omp_cli.compare:main',
            'omp-tune = omp_cli.tune:main',
            'omp-montecarlo = omp_cli.montecarlo:main',
            'omp-calibrate-camera = omp_cli.calibrate_camera:main',
            'plant_sim = omp_nodes.plant_sim:main',
            'line_detector = omp_nodes.line_detector:main',
            'compass = omp_nodes.compass:main',
            'wheel_servo = omp_nodes.wheel_servo:main',
            'backstepping_master = omp_nodes.backstepping_master:main',
            'bag_recorder = omp_nodes.bag_recorder:main',
            'composed_graph = omp_nodes.composed:main',
        ],
    },
)
