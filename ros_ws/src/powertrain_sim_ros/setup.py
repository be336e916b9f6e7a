from glob import glob

from setuptools import setup

PACKAGE = "powertrain_sim_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="powertrain_sim developers",
    maintainer_email="powertrain-sim@example.com",
    description="ROS 2 wrapper of powertrain_sim: the driveline_estimator node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "driveline_estimator = powertrain_sim_ros.main:main",
            "driveline_estimator_managed = powertrain_sim_ros.main:managed",
            "replay = powertrain_sim_ros.main:replay",
        ],
    },
)
