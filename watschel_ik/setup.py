from setuptools import setup

package_name = "watschel_ik"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "watschel_core"],
    zip_safe=True,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel forward kinematics (paper eqs. 1-5) and grid-search/closed-form inverse kinematics.",
    license="MIT",
    extras_require={"test": ["pytest", "hypothesis"]},
    entry_points={
        "console_scripts": [
            "watschel-ik = watschel_ik.cli:main",
            "ik_node = watschel_ik.ik_node:main",
        ],
    },
)
