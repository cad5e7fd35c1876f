from glob import glob

from setuptools import find_packages, setup

package_name = 'sail_boat'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Sailing RL team',
    maintainer_email='sailing@example.org',
    description="The real boat's drivers and actuator: NMEA 0183 instruments to the graph's topics, the rudder.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'nmea_node = sail_boat.nodes.nmea_node:main',
            'odom_node = sail_boat.nodes.odom_node:main',
            'wind_node = sail_boat.nodes.wind_node:main',
            'rudder_node = sail_boat.nodes.rudder_node:main',
        ],
    },
)
