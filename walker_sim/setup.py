"""Install rules of the walker_sim package (ament_python)."""

import glob
import os

from setuptools import find_packages, setup

package_name = 'walker_sim'

setup(
    name=package_name,
    version='0.1.0',
    # Every subpackage (walker_sim.core, walker_sim.loop, walker_sim.paper, ...) is picked up here.
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # the workspace's parameter files (top-level config/), so that
        # `ros2 run ... --params-file $(ros2 pkg prefix walker_sim)/share/walker_sim/config/`
        # finds them from any directory
        ('share/' + package_name + '/config',
         sorted(glob.glob(os.path.join('..', 'config', '*.yaml')))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG walker maintainers',
    maintainer_email='maintainers@cpgwalker.invalid',
    description='Simulated walker node, gait monitor node and offline analyses.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'walker_sim = walker_sim.nodes.walker_sim_node:main',
            'monitor = walker_sim.nodes.monitor_node:main',
            'recorder = walker_sim.nodes.recorder_node:main',
            'foxglove_bridge = walker_sim.nodes.foxglove_bridge:main',
            'composed = walker_sim.cli.composed:main',
        ],
    },
)
