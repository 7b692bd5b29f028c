"""Install rules of the cpgwalk_common package (ament_python)."""

from setuptools import find_packages, setup

package_name = 'cpgwalk_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'tests', 'tests.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG walker maintainers',
    maintainer_email='maintainers@cpgwalker.invalid',
    description='Plumbing shared by the CPG walker packages: parameter schema, exit codes, '
                'params files, stamps, CDR, realtime settings, ROS node helpers.',
    license='Apache-2.0',
)
