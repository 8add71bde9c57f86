# The compiled rollout loop (core/native/rollout.cpp), built by the package build
# (scikit-build-core, pyproject.toml). Every header and library comes from the Python packages
# of the build environment, which pyproject.toml pins to the versions tcopt runs with:
# Pinocchio, Boost and Eigen (cmeel prefix of libpinocchio and cmeel-eigen), ProxSuite
# (header-only, also in the cmeel prefix), MuJoCo (mujoco-core: headers and libmujoco).
cmake_minimum_required(VERSION 3.18)
project(tcopt_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

function(python_output variable code)
  execute_process(COMMAND "${Python_EXECUTABLE}" -c "${code}" OUTPUT_VARIABLE out
                  OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
  set(${variable} "${out}" PARENT_SCOPE)
endfunction()

# Located through the build environment's packages (the first on its path, as Python imports
# them), without importing MuJoCo, whose __init__ would load its renderers.
python_output(CMEEL_PREFIX
  "import cmeel.env, os; print(cmeel.env.paths_cmd('cmake').split(os.pathsep)[0])")
python_output(MUJOCO_DIR
  "import importlib.util; print(importlib.util.find_spec('mujoco').submodule_search_locations[0])")
list(PREPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")

# Pinocchio's library target brings its compile definitions, Eigen and Boost.Serialization,
# and its algorithms instantiated for double (libpinocchio_default), not compiled again here.
find_package(pinocchio CONFIG REQUIRED)
find_path(PROXSUITE_INCLUDE_DIR proxsuite/proxqp/dense/dense.hpp
          PATHS "${CMEEL_PREFIX}/include" NO_DEFAULT_PATH REQUIRED)
file(GLOB MUJOCO_LIBRARY "${MUJOCO_DIR}/libmujoco.so.*")
if(NOT MUJOCO_LIBRARY)
  message(FATAL_ERROR "no libmujoco.so.* in ${MUJOCO_DIR}")
endif()

pybind11_add_module(_rollout MODULE core/native/rollout.cpp)
target_include_directories(_rollout SYSTEM PRIVATE "${PROXSUITE_INCLUDE_DIR}" "${MUJOCO_DIR}/include")
target_link_libraries(_rollout PRIVATE pinocchio::pinocchio_default "${MUJOCO_LIBRARY}")
# The installed module finds libmujoco, Pinocchio's and Boost's libraries where pip puts their
# packages, beside core/:
# site-packages/core/native/_rollout*.so -> site-packages/{mujoco,cmeel.prefix/lib}.
set_target_properties(_rollout PROPERTIES
  INSTALL_RPATH "$ORIGIN/../../mujoco;$ORIGIN/../../cmeel.prefix/lib")
install(TARGETS _rollout LIBRARY DESTINATION core/native)
