"""Package list for setuptools: every ``lrsel`` subpackage, the top-level data folders
``models/`` and ``tasks/`` installed as ``lrsel.models`` and ``lrsel.tasks`` (see pyproject),
and the data-only folder ``lrsel/reference/data`` (shipped references), which
``find_packages`` skips for want of an ``__init__.py``: setuptools warns that it would
drop such a folder in a future release unless it is listed."""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["lrsel", "lrsel.*"])
    + ["lrsel.models", "lrsel.tasks", "lrsel.reference.data"]
)
