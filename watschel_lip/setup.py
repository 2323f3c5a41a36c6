from glob import glob

from setuptools import setup

package_name = "watschel_lip"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # The LIP parameter files (ROS 2 parameter files for lip_node --params-file).
        ("share/" + package_name + "/config", sorted(glob("../config/lip_*.yaml"))),
    ],
    install_requires=["setuptools", "numpy", "pyyaml", "matplotlib",
                      "tqdm", "watschel_core", "watschel_ik", "watschel_keyframes"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="3D-LIP walking pattern generation (Kajita, modified foot placement) for Watschel.",
    license="MIT",
    extras_require={"test": ["pytest", "scipy"]},
    entry_points={
        "console_scripts": [
            "watschel-lip = watschel_lip.cli:main",
            "lip_node = watschel_lip.lip_node:main",
        ],
    },
)
