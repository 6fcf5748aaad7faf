from glob import glob

from setuptools import find_packages, setup

package_name = 'omp_backstepping'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(
        include=[
            'omp_control', 'omp_perception', 'omp_sim', 'omp_studies', 'omp_bag', 'omp_ros',
            'omp_nodes', 'omp_cli', 'omp_cli.api']
    ),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='omp_backstepping developers',
    maintainer_email='omp-backstepping@users.noreply.github.com',
    description='Backstepping path following for a three-omni-wheel mobile platform (ROS 2 Jazzy)',
    license='MIT',
    extras_require={'test': ['pytest', 'hypothesis']},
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
            'plant_sim = omp_nodes.plant_sim:main',
            'line_detector = omp_nodes.line_detector:main',
            'compass = omp_nodes.compass:main',
            'wheel_servo = omp_nodes.wheel_servo:main',
            'backstepping_master = omp_nodes.backstepping_master:main',
            'bag_recorder = omp_nodes.bag_recorder:main',
        ],
    },
)
