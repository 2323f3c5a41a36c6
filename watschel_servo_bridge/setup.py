from setuptools import setup

package_name = "watschel_servo_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "pyserial", "ruamel.yaml", "watschel_core", "watschel_keyframes"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="The Watschel keyframe sequence over a framed serial protocol to the ATmega328P servo firmware.",
    license="MIT",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "watschel-bridge = watschel_servo_bridge.cli:main",
            "servo_bridge_node = watschel_servo_bridge.servo_bridge_node:main",
        ],
    },
)
