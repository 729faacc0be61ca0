"""Package list for setuptools: every ``lrsel`` subpackage plus the top-level data folders
``models/`` and ``tasks/`` installed as ``lrsel.models`` and ``lrsel.tasks`` (see pyproject)."""

from setuptools import find_packages, setup

setup(packages=find_packages(include=["lrsel", "lrsel.*"]) + ["lrsel.models", "lrsel.tasks"])
