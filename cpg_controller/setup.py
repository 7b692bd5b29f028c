"""Install rules of the cpg_controller package (ament_python)."""

from setuptools import find_packages, setup

package_name = 'cpg_controller'

setup(
    name=package_name,
    version='0.1.0',
    # Every subpackage (cpg_controller.core, ...) is picked up here.
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG walker maintainers',
    maintainer_email='maintainers@cpgwalker.invalid',
    description='Matsuoka CPG with delayed afferent feedback, and its per-leg node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cpg = cpg_controller.nodes.cpg_node:main',
        ],
    },
)
