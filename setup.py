"""Build hook: ship the top-level ``conf/`` folder inside the wheel as the package ``gripnet.conf``.

Everything else about the build is in pyproject.toml. ``conf/`` stays where the project layout
puts it; only the installed copy moves, so that ``pkg://gripnet.conf`` finds it.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["gripnet", "gripnet.*"]), "gripnet.conf"],
    package_dir={"gripnet.conf": "conf"},
)
