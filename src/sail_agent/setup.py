from glob import glob

from setuptools import find_packages, setup

package_name = 'sail_agent'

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
    description="Shared Q-learning on a Voronoi or k-means partition, the paper schedule, and its ROS 2 node.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'agent_node = sail_agent.nodes.agent_node:main',
        ],
    },
)
