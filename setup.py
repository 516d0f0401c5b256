import os
import subprocess
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

package_name = "cdpr_workspace"


class InstallAndWarmUp(install):
    """``setup.py install`` (what colcon build runs), then every compiled path
    of a serving node run once from the installed tree (cdpr_workspace.warmup),
    so that numba's cache beside the installed sources is complete and an
    installed node does not compile for a minute and a half before it serves.
    CDPR_WORKSPACE_NO_WARMUP=1 skips it (the node then compiles at start-up,
    and says so)."""

    def run(self):
        super().run()
        if os.environ.get("CDPR_WORKSPACE_NO_WARMUP") == "1":
            return
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [self.install_lib,
                                                                         os.environ.get("PYTHONPATH")])))
        subprocess.run([sys.executable, "-m", "cdpr_workspace.warmup"], env=env, check=True, cwd=self.install_lib)


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # What make setup builds for this machine goes into an installed tree too
    # (colcon build): the ahead-of-time module, the certification formulas, and
    # numba's on-disk cache of the kernels (its index checks the sources' size
    # and mtime, which the install keeps), so an installed node warms up from
    # the cache instead of compiling for a minute and a half.
    package_data={"": ["__pycache__/*.nbi", "__pycache__/*.nbc"],  # numba's cache, in every subpackage
                  package_name + ".compiled": ["_aot*.so"],
                  package_name + ".certify": ["_closure_cache.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    # What the node and the command line import; the ROS packages (rclpy, the
    # message packages) come from ROS itself and are declared in package.xml.
    install_requires=["numpy", "scipy", "numba", "PyYAML", "mcap", "matplotlib", "dask", "distributed", "shapely",
                      "h5py", "scikit-image", "trimesh", "tqdm", "python-flint", "sympy"],
    zip_safe=False,
    cmdclass={"install": InstallAndWarmUp},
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
