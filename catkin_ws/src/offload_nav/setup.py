from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

# one package per subsystem (src/offload_nav/<name>/); the C++ modules land in offload_nav itself
PACKAGES = ["offload_nav"] + [f"offload_nav.{sub}" for sub in
                              ("core", "world", "sim", "slam", "net", "nav", "offload", "agents", "cli", "ros", "nodes")]

setup(**generate_distutils_setup(packages=PACKAGES, package_dir={"": "src"}))
