from glob import glob

from setuptools import setup

package_name = "watschel_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # The generated robot description (urdf/generate.py): URDF, MJCF (one variant per foot design) and
        # meshes. config/twin.yaml is installed with the other config files by watschel_core.
        ("share/" + package_name + "/urdf", sorted(glob("../urdf/*.urdf") + glob("../urdf/*.xml")
                                                   + glob("../urdf/*.yaml") + glob("../urdf/*.md"))),
        ("share/" + package_name + "/urdf/feet", sorted(glob("../urdf/feet/*.xml"))),
        ("share/" + package_name + "/urdf/meshes", sorted(glob("../urdf/meshes/*.stl"))),
    ],
    install_requires=["setuptools", "numpy", "pyyaml", "mujoco==4.0.1", "numpy-stl", "imageio",
                      "imageio-ffmpeg", "matplotlib", "tqdm", "scipy", "ray==2.60.0", "watschel_core", "watschel_ik",
                      "watschel_keyframes", "watschel_lip"],
    zip_safe=False,
    maintainer="Watschel developers",
    maintainer_email="dev@watschel.invalid",
    description="Watschel's MuJoCo digital twin: URDF generator, MJCF model, headless Twin, renderer, twin_node, "
                "walk episodes and reports, timing search, the paper's evaluation.",
    license="MIT",
    extras_require={"test": ["pytest", "yourdfpy"]},
    entry_points={
        "console_scripts": [
            "watschel-sim = watschel_sim.cli:main",
            "twin_node = watschel_sim.twin_node:main",
        ],
    },
)
