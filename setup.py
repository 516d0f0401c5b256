from glob import glob

from setuptools import find_packages, setup

package_name = "cdpr_workspace"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["data/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    # What the node and the command line import; the ROS packages (rclpy, the
    # message packages) come from ROS itself and are declared in package.xml.
    install_requires=["numpy", "scipy", "numba", "PyYAML", "mcap", "matplotlib", "dask", "distributed", "shapely",
                      "h5py", "scikit-image", "trimesh", "tqdm"],
    zip_safe=False,
    maintainer="cdpr_workspace maintainers",
    maintainer_email="maintainers@cdpr-workspace.org",
    description="Workspace of cable-driven parallel robots with sagging cables",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "cdpr-workspace = cdpr_workspace.cli:main",
            "workspace_node = cdpr_workspace.cli:workspace_node",
        ],
    },
)
