from setuptools import find_packages, setup

package_name = 'sail_perception'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Sailing RL team',
    maintainer_email='sailing@example.org',
    description="Nearness Fourier state of the paper from range scans and apparent wind, and range scans "
                "from a boat's pose on the course chart: its ROS 2 nodes.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'perception_node = sail_perception.nodes.perception_node:main',
            'chart_ranger_node = sail_perception.nodes.chart_ranger_node:main',
        ],
    },
)
