# robotd.solver._native: the solver tick in C++ over Pinocchio (robotd/solver/native).
# Built by `pip install .` / `pip install -e .` through scikit-build-core (pyproject.toml); the
# build requirements there bring nanobind, Eigen (cmeel-eigen) and the `pin` wheel whose headers
# and libpinocchio_default.so this links, the same library the runtime `pin` wheel loads.
cmake_minimum_required(VERSION 3.18)
project(robotd_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# -O2, portable: no -march=native (the wheel must run on other x86_64 / aarch64 machines).
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")

# ROBOTD_NO_NATIVE=1 in the environment: a build without the compiled core, on purpose (the
# Python solver runs alone: control.solver: python; tests/test_native.py then skips, and fails
# otherwise when the module does not load).
if(DEFINED ENV{ROBOTD_NO_NATIVE} AND NOT "$ENV{ROBOTD_NO_NATIVE}" STREQUAL ""
   AND NOT "$ENV{ROBOTD_NO_NATIVE}" STREQUAL "0")
  message(STATUS "robotd: ROBOTD_NO_NATIVE is set: robotd.solver._native is not built")
  return()
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)

# Where the build environment's wheels put things, found afresh at every configure (the
# isolated build environment is a new directory each time: nothing of it may stay cached).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "
import os, sys
def find(sub):
    for p in sys.path:
        d = os.path.join(p, 'cmeel.prefix', *sub.split('/'))
        if os.path.exists(d):
            return os.path.dirname(os.path.dirname(d)) if sub.endswith('.so') else d
    return ''
print(find('include/pinocchio'), find('include/eigen3'), find('lib/libpinocchio_default.so'),
      sep=';', end='')"
  OUTPUT_VARIABLE _robotd_found RESULT_VARIABLE _robotd_rc)
list(LENGTH _robotd_found _n)
if(NOT _robotd_rc EQUAL 0 OR NOT _n EQUAL 3)
  message(FATAL_ERROR "robotd: cannot look for Pinocchio and Eigen with ${Python_EXECUTABLE}")
endif()
list(GET _robotd_found 0 PINOCCHIO_INCLUDE)
list(GET _robotd_found 1 EIGEN_INCLUDE)
list(GET _robotd_found 2 CMEEL_PREFIX)
if(NOT PINOCCHIO_INCLUDE OR NOT EIGEN_INCLUDE OR NOT CMEEL_PREFIX)
  message(FATAL_ERROR "robotd: the native solver needs the `pin` wheel (Pinocchio headers and "
    "libpinocchio_default.so) and `cmeel-eigen` in the build environment; found pinocchio="
    "'${PINOCCHIO_INCLUDE}' eigen='${EIGEN_INCLUDE}' lib='${CMEEL_PREFIX}'")
endif()
get_filename_component(PINOCCHIO_INCLUDE "${PINOCCHIO_INCLUDE}" DIRECTORY)
message(STATUS "robotd: Pinocchio from ${CMEEL_PREFIX}, Eigen from ${EIGEN_INCLUDE}")

execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE _nb_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
set(nanobind_DIR "${_nb_dir}" CACHE PATH "nanobind's CMake directory" FORCE)
find_package(nanobind CONFIG REQUIRED)

file(GLOB ROBOTD_NATIVE_SOURCES CONFIGURE_DEPENDS
     "${CMAKE_CURRENT_SOURCE_DIR}/robotd/solver/native/*.cpp"
     "${CMAKE_CURRENT_SOURCE_DIR}/robotd/solver/native/tracks/*.cpp")
# -DROBOTD_NATIVE_PROFILE=ON: keep the symbols and add -g (for perf / valgrind --tool=callgrind).
option(ROBOTD_NATIVE_PROFILE "keep symbols and debug info in _native (profiling)" OFF)
if(ROBOTD_NATIVE_PROFILE)
  nanobind_add_module(_native NB_STATIC NOMINSIZE NOSTRIP ${ROBOTD_NATIVE_SOURCES})
  target_compile_options(_native PRIVATE -g)
else()
  nanobind_add_module(_native NB_STATIC NOMINSIZE ${ROBOTD_NATIVE_SOURCES})
endif()
target_include_directories(_native PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/robotd/solver/native")
# GCC's -O2 vectorises a loop only when no remainder is needed (its "very-cheap" cost model);
# the solver's small loops (Cholesky's column updates: axpys) have run-time lengths. This stays
# portable (SSE2 on x86_64, NEON on aarch64: the baseline ISAs) and leaves the numbers as they
# are (no reassociation: reductions are not vectorised without -ffast-math).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(_native PRIVATE -fvect-cost-model=dynamic)
endif()
target_include_directories(_native SYSTEM PRIVATE "${PINOCCHIO_INCLUDE}" "${EIGEN_INCLUDE}")
# What Pinocchio's own CMake config (pinocchioTargets.cmake) sets for its users: without the
# boost limits its joint variant does not compile, and the template instantiation makes the
# algorithms come from libpinocchio_default.so instead of being compiled here.
target_compile_definitions(_native PRIVATE
  BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
  BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12
  PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
target_link_libraries(_native PRIVATE "${CMEEL_PREFIX}/lib/libpinocchio_default.so")
# Installed as site-packages/robotd/solver/_native*.so beside site-packages/cmeel.prefix (normal
# and editable installs alike): found there without LD_LIBRARY_PATH.
set_target_properties(_native PROPERTIES
  INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib"
  BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _native LIBRARY DESTINATION robotd/solver)
