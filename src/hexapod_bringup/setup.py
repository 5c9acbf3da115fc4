from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hexapod_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/systemd', glob('systemd/*')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    # colcon test picks pytest (not unittest) from the test extra; colcon.meta passes
    # --timeout, which needs pytest-timeout.
    extras_require={'test': ['pytest', 'pytest-timeout']},
    zip_safe=True,
    maintainer='Hexapod torque-RL maintainers',
    maintainer_email='maintainers@hexapod-torque-rl.org',
    description='Graph bringup without ros2 launch, keyboard teleop, and the make-sim scenario.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bringup = hexapod_bringup.bringup:main',
            'teleop_keyboard = hexapod_bringup.teleop_keyboard:main',
            'run_sim = hexapod_bringup.run_sim:main',
            'run_stairs = hexapod_bringup.stairs:main',
            'record = hexapod_bringup:record_entry',
        ],
    },
)
