from setuptools import find_packages, setup

package_name = 'sail_teleop'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['web/*.html', 'web/*.js']},  # the web console's page
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Sailing RL team',
    maintainer_email='sailing@example.org',
    description="The human teacher's keyboard teleop and a scripted tacking teacher (autopilot).",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'keyboard_node = sail_teleop.nodes.keyboard_node:main',
            'teleop_node = sail_teleop.nodes.teleop_node:main',
            'autopilot_node = sail_teleop.nodes.autopilot_node:main',
            'person_node = sail_teleop.nodes.person_node:main',
            'web_console_node = sail_teleop.nodes.web_console_node:main',
        ],
    },
)
