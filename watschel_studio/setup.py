from setuptools import setup

package_name = "watschel_studio"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "viser", "yourdfpy", "watschel_sim", "watschel_servo_bridge"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel keyframe studio: a local web page (viser) to build gaits with IK/FK sliders, "
                "keyframe editing, a validated save, kinematic and physics previews, and publishing.",
    license="MIT",
    extras_require={"test": ["pytest", "playwright"]},
    entry_points={"console_scripts": ["watschel-studio = watschel_studio.cli:main"]},
)
