from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=["offload_nav", "offload_nav.nodes", "offload_nav.agents"], package_dir={"": "src"}))
