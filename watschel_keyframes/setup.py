from setuptools import setup

package_name = "watschel_keyframes"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "pyyaml", "ruamel.yaml", "watschel_core", "watschel_ik"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel keyframe sequences: gait files (timing, the one round-trip writer) and the keyframe_publisher node.",
    license="MIT",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "keyframe_publisher = watschel_keyframes.publisher_node:main",
        ],
    },
)
