"""Package layout: ``keypose_flow`` (engine + core) and the ``plugins/`` folder installed as
``keypose_flow_plugins`` (never as a top-level package literally named ``plugins``)."""
from setuptools import find_packages, setup

core = find_packages(include=["keypose_flow", "keypose_flow.*"])
bundled = ["keypose_flow_plugins"] + [
    "keypose_flow_plugins." + p for p in find_packages(where="plugins")
]
setup(
    packages=core + bundled,
    package_dir={"keypose_flow_plugins": "plugins"},
    package_data={"keypose_flow": ["data/*", "data/**/*"]},
    include_package_data=True,
)
