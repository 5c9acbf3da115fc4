from setuptools import find_packages, setup

PACKAGE = 'hexapod_integration_tests'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['setuptools'],
    # colcon test picks pytest (not unittest) from the test extra; colcon.meta passes
    # --timeout, which needs pytest-timeout.
    extras_require={'test': ['pytest', 'pytest-timeout']},
    zip_safe=True,
    maintainer='Hexapod torque-RL maintainers',
    maintainer_email='maintainers@hexapod-torque-rl.org',
    description=('Cross-package and whole-graph tests: the ROS graph in simulation, the '
                 'install layout, training against deployment, the documentation.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
