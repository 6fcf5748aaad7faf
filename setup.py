from glob import glob

from setuptools import find_packages, setup

package_name = 'omp_backstepping'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['omp_control', 'omp_perception', 'omp_sim', 'omp_ros', 'omp_bag']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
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
            'omp-sim = omp_sim.cli:main',
            'omp-launch = omp_sim.launch_cli:main',
            'omp-bag-info = omp_bag.info:main',
            'omp-bag-repair = omp_bag.repair:main',
            'omp-replay = omp_bag.replay:main',
            'omp-plot = omp_sim.plot_cli:main',
            'omp-report = omp_sim.report:main',
            'plant_sim = omp_sim.plant_node:main',
            'line_detector = omp_perception.line_detector_node:main',
            'compass = omp_perception.compass_node:main',
            'wheel_servo = omp_control.wheel_servo_node:main',
            'backstepping_master = omp_control.master_node:main',
            'bag_recorder = omp_bag.recorder_node:main',
        ],
    },
)
