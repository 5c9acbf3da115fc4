from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hexapod_hil'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    # colcon test picks pytest (not unittest) from the test extra; colcon.meta passes
    # --timeout, which needs pytest-timeout.
    extras_require={'test': ['pytest', 'pytest-timeout']},
    zip_safe=True,
    maintainer='Hexapod torque-RL maintainers',
    maintainer_email='maintainers@hexapod-torque-rl.org',
    description='Hardware-in-the-loop simulation: MuJoCo behind the emulated Dynamixel bus '
                'and EBIMU serial line.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hil_sim = hexapod_hil:hil_sim_entry',
        ],
    },
)
