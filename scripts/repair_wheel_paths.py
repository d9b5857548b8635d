"""Rewrite the build-machine paths baked into the ROS 2 wheels' cmake exports.

The wheels were built under /opt/python/cp311-cp311; CMake refuses include directories that
do not exist, so every `*__rosidl_generator_pyExport.cmake` gets this interpreter's paths.
"""
import pathlib
import sys
import sysconfig

import numpy

BAKED_PREFIX = "/opt/python/cp311-cp311"
BAKED_PYTHON_INCLUDE = BAKED_PREFIX + "/include/python3.11"


def repair(prefix: pathlib.Path) -> int:
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    changed = 0
    for export in prefix.glob("share/*/cmake/*__rosidl_generator_pyExport.cmake"):
        text = export.read_text()
        fixed = text.replace(BAKED_PYTHON_INCLUDE, python_include)
        start = fixed.find(BAKED_PREFIX)
        while start != -1:
            end = fixed.find("numpy/_core/include", start)
            if end == -1:
                raise SystemExit(f"repair_wheel_paths: unknown baked path in {export}")
            fixed = fixed[:start] + numpy_include + fixed[end + len("numpy/_core/include"):]
            start = fixed.find(BAKED_PREFIX)
        if fixed != text:
            export.write_text(fixed)
            changed += 1
    return changed


if __name__ == "__main__":
    count = repair(pathlib.Path(sys.argv[1]))
    print(f"repair_wheel_paths: {count} cmake exports repaired", file=sys.stderr)
