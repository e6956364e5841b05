"""``vlmexplore ros2-interfaces``: generate and install the ROS 2 interface packages the package
registry lacks (``nav2_msgs`` with ``NavigateToPose``, ``tf2_msgs`` with ``TFMessage``), named as
upstream so that they match a real Nav2 and TF by name, into this Python environment.

The definitions are copied from upstream (``interfaces/``, licences in NOTICE); the tools are
the registry's ROS 2 wheels that the ``ros2`` extra installs (ament_cmake, rosidl generators) plus
cmake and a C/C++ compiler. The environment itself is the ament prefix: each package is configured
with ``CMAKE_PREFIX_PATH`` and ``CMAKE_INSTALL_PREFIX`` set to ``sys.prefix`` and installed there,
so it imports with no environment variables. The wheels' exported CMake files name the Python and
NumPy include folders of the machine that built them; those names are rewritten to this
environment's own first (once; the files are otherwise untouched).
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from importlib import resources
from pathlib import Path

from vlmexplore.core.errors import UserError

log = logging.getLogger(__name__)

PACKAGES = ("tf2_msgs", "nav2_msgs")  # what each one provides: see MODULES
MODULES = {"tf2_msgs": "tf2_msgs.msg", "nav2_msgs": "nav2_msgs.action"}
TOOLS_HINT = 'pip install "vlmexplore[ros2]"'
# The include folders as the wheels' build machines wrote them into exported CMake files.
FOREIGN_PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
FOREIGN_NUMPY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include")


def installed(name: str) -> bool:
    """Whether the interface package ``name`` imports in this interpreter."""
    import importlib

    try:
        importlib.import_module(MODULES[name])
    except ImportError:
        return False
    return True


def fix_exported_paths(prefix: Path) -> int:
    """Point the wheels' exported CMake files at this environment's Python and NumPy headers;
    returns how many files changed."""
    import numpy

    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for path in (prefix / "share").glob("*/cmake/*.cmake"):
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        if "/opt/python/" not in text:
            continue
        new = FOREIGN_NUMPY_INCLUDE.sub(np_inc, text)
        new = FOREIGN_PY_INCLUDE.sub(py_inc, new)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed += 1
    return changed


def _check_tools(prefix: Path) -> str:
    missing = [name for name in ("ament_cmake", "rosidl_default_generators", "geometry_msgs", "action_msgs")
               if not (prefix / "share" / name).is_dir()]
    if missing:
        raise UserError(f"the ROS 2 build tools are not installed in {prefix} (missing {', '.join(missing)}); "
                        f"run: {TOOLS_HINT}")
    cmake = shutil.which("cmake", path=f"{prefix / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}")
    if cmake is None:
        raise UserError(f"cmake not found; run: {TOOLS_HINT} (it brings cmake)")
    for cc in ("cc", "c++"):
        if shutil.which(cc) is None:
            raise UserError(f"no C/C++ compiler ({cc}) on PATH; install one (Debian: apt-get install g++)")
    return cmake


def _run(cmd: list[str], env: dict[str, str], what: str) -> None:
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stdout + res.stderr).strip().splitlines()[-15:]
        log.error("%s failed:\n%s", what, "\n".join(tail))
        last = tail[-1] if tail else ""
        raise UserError(f"{what} failed (exit {res.returncode}): {last[:300]} (run with -v for the log)")


def build_package(name: str, prefix: Path, cmake: str, work: Path) -> float:
    """Configure, build and install one interface package into ``prefix``; returns seconds."""
    t0 = time.monotonic()
    src = work / "src" / name
    with resources.as_file(resources.files("vlmexplore.ros2") / "interfaces" / name) as pkg:
        shutil.copytree(pkg, src)
    build = work / "build" / name
    env = {**os.environ, "AMENT_PREFIX_PATH": str(prefix), "CMAKE_PREFIX_PATH": str(prefix),
           "PATH": f"{prefix / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}
    _run([cmake, "-S", str(src), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}",
          f"-DCMAKE_INSTALL_PREFIX={prefix}", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF",
          "-DCMAKE_BUILD_TYPE=Release"], env, f"configuring {name}")
    jobs = str(max(1, min(4, os.cpu_count() or 1)))
    _run([cmake, "--build", str(build), "--parallel", jobs], env, f"building {name}")
    _run([cmake, "--install", str(build)], env, f"installing {name}")
    return time.monotonic() - t0


def main(force: bool = False, echo=print) -> int:  # type: ignore[no-untyped-def]
    """Build whatever of PACKAGES does not import yet (all of them with ``force``)."""
    prefix = Path(sys.prefix)
    todo = [n for n in PACKAGES if force or not installed(n)]
    if not todo:
        echo(f"ros2-interfaces: {', '.join(PACKAGES)} already installed in {prefix}")
        return 0
    cmake = _check_tools(prefix)
    n = fix_exported_paths(prefix)
    if n:
        echo(f"ros2-interfaces: pointed {n} exported CMake file(s) at this environment's Python and NumPy headers")
    with tempfile.TemporaryDirectory(prefix="vlmexplore-ros2-") as tmp:
        for name in todo:
            echo(f"ros2-interfaces: building {name} into {prefix} ...")
            secs = build_package(name, prefix, cmake, Path(tmp))
            echo(f"ros2-interfaces: {name} installed in {secs:.0f} s")
    import importlib

    importlib.invalidate_caches()
    broken = [n for n in todo if not _imports_in_fresh_interpreter(n)]
    if broken:
        raise UserError(f"built {', '.join(broken)} but it does not import from {sys.executable}")
    return 0


def _imports_in_fresh_interpreter(name: str) -> bool:
    code = f"import {MODULES[name]}"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120).returncode == 0
