# ffadapt's compiled core (cpp/README.md). Built by scikit-build-core during pip install;
# FFADAPT_BUILD_CORE=OFF (environment variable FFADAPT_BUILD_CORE=0) installs the pure Python
# package without asking for a C++ compiler.
cmake_minimum_required(VERSION 3.18)
project(ffadapt LANGUAGES NONE)

option(FFADAPT_BUILD_CORE "Build the compiled closed-loop core ffadapt._core" ON)
if(NOT FFADAPT_BUILD_CORE)
  message(STATUS "ffadapt: FFADAPT_BUILD_CORE is off, installing without the compiled core")
  return()
endif()

enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
# Pinocchio's headers, libraries and CMake package come with the pin wheel (cmeel.prefix)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import cmeel; print(cmeel.__path__[0] + '.prefix')"
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(nanobind CONFIG REQUIRED)
find_package(pinocchio REQUIRED)

# NOMINSIZE: nanobind compiles with -Os otherwise (aba 20 us instead of 2.3 us);
# NOSTRIP: keep the symbols, so that a profile (perf) names the core's functions (1.2 MB)
nanobind_add_module(_core NOMINSIZE NOSTRIP
  cpp/bindings.cpp
  cpp/src/model.cpp
  cpp/src/regressor.cpp
  cpp/src/consistency.cpp
  cpp/src/dynamics.cpp
  cpp/src/adaptive.cpp
  cpp/src/dls.cpp
  cpp/src/trajectory.cpp
  cpp/src/plant.cpp
  cpp/src/noise.cpp
  cpp/src/sensors.cpp
  cpp/src/navigation.cpp
  cpp/src/actuators.cpp
  cpp/src/recorder.cpp
  cpp/src/simulator.cpp)
target_include_directories(_core PRIVATE cpp/include)
target_link_libraries(_core PRIVATE pinocchio::pinocchio)
# the libraries are found in site-packages/cmeel.prefix/lib, beside the installed package
# (the build environment's absolute path is gone after an isolated build)
set_target_properties(_core PROPERTIES
  INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib"
  BUILD_WITH_INSTALL_RPATH OFF)
install(TARGETS _core LIBRARY DESTINATION ffadapt)

# the type stubs ffadapt/_core.pyi, generated from the built module (so that mypy checks
# ffadapt/sim/compiled.py against the real signatures) and installed beside it
nanobind_add_stub(_core_stub
  MODULE _core
  OUTPUT _core.pyi
  PYTHON_PATH $<TARGET_FILE_DIR:_core>
  DEPENDS _core)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_core.pyi" DESTINATION ffadapt)
if(SKBUILD_STATE STREQUAL "editable")
  # an editable install imports ffadapt/ from the checkout, and type checkers look for the
  # stub there (they do not follow the editable redirect): a copy, ignored by git
  set(FFADAPT_CHECKOUT_STUB "${PROJECT_SOURCE_DIR}/ffadapt/_core.pyi")
  add_custom_command(
    OUTPUT "${FFADAPT_CHECKOUT_STUB}"
    COMMAND "${CMAKE_COMMAND}" -E copy "${CMAKE_CURRENT_BINARY_DIR}/_core.pyi" "${FFADAPT_CHECKOUT_STUB}"
    DEPENDS "${CMAKE_CURRENT_BINARY_DIR}/_core.pyi")
  add_custom_target(_core_stub_checkout ALL DEPENDS "${FFADAPT_CHECKOUT_STUB}")
endif()
