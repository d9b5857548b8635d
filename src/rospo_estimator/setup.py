import importlib.util
import json
import os
import sys
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_ext import build_ext

package_name = "rospo_estimator"
here = Path(__file__).resolve().parent
# core/native.py by its path: importing the package would run its choice of core (and, after an
# edit, say on stderr that the old build is stale) inside the build itself.
_spec = importlib.util.spec_from_file_location("_rospo_native", here / "rospo_estimator" / "core" / "native.py")
native = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(native)
COMPILED_MODULES, GROUP, MANIFEST, source_digest = (native.COMPILED_MODULES, native.GROUP, native.MANIFEST,
                                                    native.source_digest)

# The estimator's per-sample modules compiled by mypyc: the same source, run as C (about
# twice as fast; the outputs are bitwise those of the Python). Without mypyc, or with
# ROSPO_PURE_PYTHON=1, the package is the Python source alone.
sources = [f"rospo_estimator/core/{name}.py" for name in COMPILED_MODULES]
ext_modules = []
# Only commands that build compile (colcon also runs setup.py for its metadata and help).
args = sys.argv[1:]
building = (any(arg in ("build", "build_ext", "develop", "install", "bdist_wheel", "editable_wheel") for arg in args)
            and not any(arg.startswith("--help") or arg == "--dry-run" for arg in args))
if building and os.environ.get("ROSPO_PURE_PYTHON", "") in ("", "0"):
    try:
        from mypyc.build import mypycify
    except ImportError:
        print("rospo_estimator: mypyc is not installed; the core stays pure Python", file=sys.stderr)
    else:
        # Its C files go where the build goes (colcon passes the place), not beside the sources.
        build_base = next((args[i + 1] for i, arg in enumerate(args[:-1])
                           if arg in ("--build-base", "--build-directory", "-b")), "build")
        ext_modules = mypycify(["--ignore-missing-imports", *sources], opt_level="3",
                               separate=[(sources, GROUP.removesuffix("__mypyc"))],
                               target_dir=os.path.join(build_base, "mypyc"))


class BuildExtWithManifest(build_ext):
    """Records which sources the compiled modules were made from, so that an edited source
    is never shadowed by an old build (core/native.py reads it)."""

    def run(self):
        super().run()
        if not ext_modules:
            return
        group = next(ext for ext in self.extensions if ext.name.startswith(GROUP))
        target = Path(self.get_ext_fullpath(group.name)).parent / MANIFEST
        target.write_text(json.dumps({name: source_digest((here / path).read_bytes())
                                      for name, path in zip(COMPILED_MODULES, sources)}, indent=1))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    ext_modules=ext_modules,
    cmdclass={"build_ext": BuildExtWithManifest},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="rospo developers",
    maintainer_email="rospo@example.org",
    description="Decentralized estimator of an unknown planar load.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent = rospo_estimator.nodes.agent:main",
            "bridge = rospo_estimator.nodes.bridge:main",
            "platform_sim = rospo_estimator.nodes.platform_sim:main",
            "link = rospo_estimator.nodes.link:main",
        ],
    },
)
