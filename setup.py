"""Package layout that pyproject.toml cannot express alone: src/angionav plus the root conf/ as angionav.conf."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages("src"), "angionav.conf"],
    package_dir={"": "src", "angionav.conf": "conf"},
)
