"""Compile core/native/rollout.cpp into core/native/_rollout*.so: `python -m core.native.build`.

Everything it needs comes with the installed Python packages: Pinocchio, ProxSuite, Boost and
Eigen headers from the cmeel prefix (pin, proxsuite, cmeel-eigen), MuJoCo's headers and shared
library from the mujoco wheel, pybind11's headers. The Makefile runs it after installing; it
rebuilds only when the source is newer than the library (about 3 min on 2 cores).
"""

from __future__ import annotations

import os
import pathlib
import shlex
import subprocess
import sys
import sysconfig
import time

import mujoco
import pybind11

HERE = pathlib.Path(__file__).resolve().parent
SOURCE = HERE / "rollout.cpp"
TARGET = HERE / f"_rollout{sysconfig.get_config_var('EXT_SUFFIX')}"
FLAGS = os.environ.get("TCOPT_NATIVE_FLAGS", "-O2 -march=native")
"""Optimisation flags; the library is built on the machine that runs it."""
DEFINES = ["NDEBUG", "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12"]
"""Pinocchio's own compile definitions (its CMake targets' INTERFACE_COMPILE_DEFINITIONS)."""


def command() -> list[str]:
    prefix = pathlib.Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    mj = pathlib.Path(mujoco.__file__).parent
    (mj_lib,) = mj.glob("libmujoco.so.*")
    includes = [prefix / "include", prefix / "include" / "eigen3", mj / "include",
                pybind11.get_include(), sysconfig.get_paths()["include"]]
    return [
        os.environ.get("CXX", "g++"), *shlex.split(FLAGS), "-std=c++17", "-shared", "-fPIC",
        "-fvisibility=hidden", *(f"-D{d}" for d in DEFINES), *(f"-isystem{i}" for i in includes),
        str(SOURCE), "-o", str(TARGET),
        f"-L{prefix / 'lib'}", "-lboost_serialization", f"-Wl,-rpath,{prefix / 'lib'}",
        str(mj_lib), f"-Wl,-rpath,{mj}",
    ]


def main() -> int:
    if TARGET.exists() and TARGET.stat().st_mtime >= SOURCE.stat().st_mtime:
        print(f"tcopt: {TARGET.name} is up to date")
        return 0
    print(f"tcopt: compiling {SOURCE.name} (about 3 min) ...", flush=True)
    started = time.perf_counter()
    done = subprocess.run(command())
    if done.returncode != 0:
        print("tcopt: compiling the native rollout failed (see the compiler's messages above)",
              file=sys.stderr)
        return done.returncode
    print(f"tcopt: built {TARGET.name} in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
