from glob import glob

from setuptools import find_packages, setup

package_name = 'sail_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Sailing RL team',
    maintainer_email='sailing@example.org',
    description="The node graph runner, the headless experiment (sail-experiment), its report (sail-report) "
                "and the generated lakes' tool (sail-lake).",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sail-experiment = sail_bringup.experiment:main',
            'sail-report = sail_bringup.report:main',
            'sail-demo = sail_bringup.demo:main',
            'sail-lake = sail_bringup.lakes:main',
            'bag_recorder_node = sail_bringup.nodes.bag_recorder_node:main',
        ],
    },
)
