from setuptools import find_packages, setup

package_name = 'sail_common'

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
    description="Shared rclpy plumbing of the sailing nodes: QoS profiles, ranged parameters, fault counting, main().",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sail-warm = sail_common.warm:main',
        ],
    },
)
