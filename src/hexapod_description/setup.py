from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hexapod_description'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['mjcf/*.xml', 'urdf/*.urdf']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/urdf', glob(f'{PACKAGE}/urdf/*.urdf')),
        (f'share/{PACKAGE}/mjcf', glob(f'{PACKAGE}/mjcf/*.xml')),
    ],
    install_requires=['setuptools'],
    # colcon test picks pytest (not unittest) from the test extra; colcon.meta passes
    # --timeout, which needs pytest-timeout.
    extras_require={'test': ['pytest', 'pytest-timeout']},
    zip_safe=True,
    maintainer='Hexapod torque-RL maintainers',
    maintainer_email='maintainers@hexapod-torque-rl.org',
    description='Hexapod robot constants, URDF, MJCF robot and terrain scenes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
