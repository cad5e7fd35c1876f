from glob import glob

from setuptools import find_packages, setup

package_name = 'sail_sim'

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
    description="The sailing world of the paper: wind, boats, course, range sensors, rewards, and its ROS 2 node.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = sail_sim.nodes.sim_node:main',
            'referee_node = sail_sim.nodes.referee_node:main',
            'world_node = sail_sim.nodes.world_node:main',
        ],
    },
)
