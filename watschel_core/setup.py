from glob import glob

from setuptools import setup

package_name = "watschel_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the one geometry file, the one servo calibration, the gaits and the LIP configs
        ("share/" + package_name + "/config", sorted(glob("../config/*.yaml"))),
        ("share/" + package_name + "/config/gaits", sorted(glob("../config/gaits/*.yaml"))),
    ],
    install_requires=["setuptools", "numpy", "pyyaml", "rosbags"],  # rosbags: watschel_core.bag (recording)
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel's shared base: geometry/servo config, checked numbers, the keyframe-sequence contract, "
                "names, ROS helpers.",
    license="MIT",
    extras_require={"test": ["pytest", "hypothesis"]},
)
