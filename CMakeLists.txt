cmake_minimum_required(VERSION 3.16)
project(voom VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Opt-in only: Debian's Ceres is built without -march=native, and mixing Eigen
# alignment assumptions across that boundary is a known source of crashes.
option(VOOM_NATIVE "Build with -march=native (not portable, see README)" OFF)
option(VOOM_BUILD_TESTS "Build the gtest suite" ON)
# libFuzzer targets in fuzz/ (clang++ only; bench/fuzz.sh builds and runs them).
option(VOOM_FUZZ "Build the libFuzzer targets (clang++)" OFF)
# The Python module `voom` (python/, pybind11): built when pybind11 and the Python headers
# are found (scripts/install-deps.sh installs them). Its shared object links the static
# modules, so they are compiled position-independent whenever it is on (found or not, so the
# libraries' build does not depend on what is installed).
option(VOOM_PYTHON "Build the Python module (pybind11)" ON)
if(VOOM_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Sanitizer build of voom's own code (the libraries it links are not instrumented):
# -DVOOM_SANITIZE=address,undefined (ASan+UBSan, what .ci/run builds) or =thread (TSan,
# bench/tsan.sh). UBSan reports are fatal (-fno-sanitize-recover). Use with
# -DCMAKE_BUILD_TYPE=RelWithDebInfo for line numbers in the reports (.ci/run sets its flags
# to -O1 -g1: half gcc's compile time of -O2 -g, line numbers kept).
set(VOOM_SANITIZE "" CACHE STRING "Sanitizers for voom's code, e.g. address,undefined or thread")
if(VOOM_SANITIZE)
  set(_voom_san_flags -fsanitize=${VOOM_SANITIZE} -fno-omit-frame-pointer)
  if(VOOM_SANITIZE MATCHES "undefined")
    list(APPEND _voom_san_flags -fno-sanitize-recover=undefined)
  endif()
  add_compile_options(${_voom_san_flags})
  add_link_options(-fsanitize=${VOOM_SANITIZE})
  message(STATUS "voom: sanitizers ${VOOM_SANITIZE}")
endif()
if(VOOM_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(Ceres REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# libdeflate (Debian libdeflate-dev, already a dependency of OpenCV's libtiff-dev): inflates the
# PNG frames of a sequence 2.4x faster than libpng's zlib (src/io/png_decoder.cpp). Debian's
# 1.14 ships no CMake package.
find_path(LIBDEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(LIBDEFLATE_LIBRARY deflate REQUIRED)
include(GNUInstallDirs)

# A module is a static library built from src/<name>/*.cpp (or <name>/*.cpp for
# the top-level export/ and viewer/ folders) with public headers in include/.
function(voom_module name dir)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT _srcs)
    # A module that has no sources yet still links.
    set(_srcs ${CMAKE_CURRENT_BINARY_DIR}/voom_${name}_empty.cpp)
    file(WRITE ${_srcs} "namespace voom { void voom_${name}_empty() {} }\n")
  endif()
  add_library(voom_${name} STATIC ${_srcs})
  # Installed modules find their headers under the install prefix (see Install below).
  target_include_directories(voom_${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(voom_${name} PUBLIC cxx_std_17)
  target_link_libraries(voom_${name} PUBLIC ${ARGN})
endfunction()

# Layers (README, "Library: voom::System"; tests/static/check_layers.py checks includes and these links): a
# module links only modules of lower layers.
#   0 core   1 io   2 features, objects, eval   3 map, synth   4 tracking, export, viewer
#   5 mapping   6 system   7 the voom binary (src/cli), the Python module, examples/
voom_module(core src/core Eigen3::Eigen opencv_core spdlog::spdlog Threads::Threads)
if(VOOM_SANITIZE)
  # The installed static libraries of a sanitizer build need the sanitizer runtime: a consumer
  # of the package (find_package(voom)) links it through voom::core.
  target_link_options(voom_core INTERFACE $<INSTALL_INTERFACE:-fsanitize=${VOOM_SANITIZE}>)
endif()
voom_module(io src/io voom_core opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
target_include_directories(voom_io PRIVATE ${LIBDEFLATE_INCLUDE_DIR})
# By name, not path, so that the installed package links the consumer's own -ldeflate.
target_link_libraries(voom_io PRIVATE deflate)
voom_module(eval src/eval voom_io)
voom_module(objects src/objects voom_io Ceres::ceres)
voom_module(features src/features voom_core opencv_features2d opencv_imgproc)
voom_module(map src/map voom_features)
voom_module(tracking src/tracking voom_map Ceres::ceres opencv_calib3d)
voom_module(mapping src/mapping voom_map voom_tracking voom_objects voom_io Ceres::ceres)
# Private headers of a module stay in src/<module>/ and are included as "<module>/x.h":
# the optimisers' Ceres residuals (src/tracking/reprojection_residuals.h) are shared by
# tracking's pose optimiser and mapping's local BA.
target_include_directories(voom_tracking PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(voom_mapping PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
voom_module(synth src/synth voom_objects voom_io opencv_imgproc)
# voom::System (include/voom/system.h): owns the threads (prefetch, local mapping); its
# private headers stay in src/system/.
voom_module(system src/system voom_mapping voom_io)
target_include_directories(voom_system PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/system)

voom_module(export export voom_map voom_objects voom_io)
voom_module(viewer viewer voom_map voom_io)
# Heavy libraries stay inside their module: PCL / OctoMap / Open3D in export/,
# EGL / OpenGL in viewer/ (see export/CMakeLists.txt and viewer/CMakeLists.txt).
include(export/CMakeLists.txt)
include(viewer/CMakeLists.txt)

# Two executables (src/cli/commands.h): `voom`, and voom-export for the commands that need
# PCL / Open3D / OctoMap (export, compare), which `voom` execs from beside itself or from
# libexec/voom/, so that `voom run` does not load their hundred shared libraries.
file(RELATIVE_PATH VOOM_LIBEXEC_FROM_BIN /${CMAKE_INSTALL_BINDIR} /${CMAKE_INSTALL_LIBEXECDIR}/voom)
add_executable(voom-export src/cli/export_main.cpp src/cli/cli_main.cpp src/cli/cmd_export.cpp
                           src/cli/cmd_compare.cpp)
target_include_directories(voom-export PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(voom-export PRIVATE voom_export voom_eval voom_io voom_map CLI11::CLI11)
add_executable(voom src/cli/main.cpp src/cli/cli_main.cpp src/cli/forward.cpp src/cli/cmd_run.cpp
                    src/cli/cmd_render.cpp src/cli/cmd_eval.cpp src/cli/cmd_synth.cpp)
target_include_directories(voom PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(voom PRIVATE VOOM_LIBEXEC_FROM_BIN="${VOOM_LIBEXEC_FROM_BIN}")
target_link_libraries(voom PRIVATE voom_system voom_eval voom_synth voom_viewer CLI11::CLI11)
add_dependencies(voom voom-export)  # building `voom` gives a complete command

if(VOOM_PYTHON)
  add_subdirectory(python)
endif()

include(cmake/install.cmake)

if(VOOM_FUZZ)
  include(fuzz/CMakeLists.txt)
endif()

if(VOOM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
