from glob import glob

from setuptools import setup

package_name = "watschel_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
        ("share/" + package_name + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools", "watschel_sim", "watschel_servo_bridge"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel bring-up: the main job (the headless pipeline, `make demo`), node parameter files and "
                "launch files for the twin and the robot.",
    license="MIT",
    extras_require={"test": ["pytest"]},
    entry_points={"console_scripts": ["watschel-demo = watschel_bringup.demo:main"]},
)
