# ctest: the installed package works for a consumer. Installs the build tree into a temporary
# prefix, configures examples/run_sequence against it with find_package(voom) (and nothing
# from the build or source tree), builds it, makes a short synthetic sequence with the
# installed `voom` binary and runs the example on it. With VOOM_PYTHON_EXECUTABLE, also imports
# the installed Python module from PREFIX/VOOM_PYTHON_INSTALL_DIR (nothing of the build tree on
# the path) and reads the camera file through it.
# Arguments: VOOM_BUILD_DIR, VOOM_SOURCE_DIR, WORK_DIR, CMAKE_BUILD_TYPE; optional
# VOOM_PYTHON_EXECUTABLE, VOOM_PYTHON_INSTALL_DIR.
cmake_minimum_required(VERSION 3.16)

function(run_step name)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT code EQUAL 0)
    message(FATAL_ERROR "${name} failed (${code}):\n${out}\n${err}")
  endif()
  set(STEP_OUTPUT "${out}" PARENT_SCOPE)
  string(TIMESTAMP now "%s")
  math(EXPR seconds "${now} - ${START}")
  message(STATUS "${name}: done (${seconds} s since start)")
endfunction()

string(TIMESTAMP START "%s")
file(REMOVE_RECURSE ${WORK_DIR})
set(PREFIX ${WORK_DIR}/prefix)

run_step("cmake --install" ${CMAKE_COMMAND} --install ${VOOM_BUILD_DIR} --prefix ${PREFIX})
foreach(required bin/voom include/voom/system.h)
  if(NOT EXISTS ${PREFIX}/${required})
    message(FATAL_ERROR "the install has no ${required}")
  endif()
endforeach()
file(GLOB_RECURSE config_files ${PREFIX}/*/voomConfig.cmake)
file(GLOB_RECURSE version_files ${PREFIX}/*/voomConfigVersion.cmake)
if(NOT config_files OR NOT version_files)
  message(FATAL_ERROR "the install has no voomConfig.cmake / voomConfigVersion.cmake")
endif()
# The installed headers need only the -dev packages voom-dev depends on: none includes a
# library kept inside a module's implementation (Ceres, CLI11, PCL, OctoMap, Open3D, EGL/GL).
file(GLOB_RECURSE installed_headers ${PREFIX}/include/voom/*.h)
foreach(header IN LISTS installed_headers)
  file(STRINGS ${header} private_includes REGEX "^[ \t]*#[ \t]*include[ \t]*<(ceres|CLI|pcl|octomap|open3d|EGL|GL)/")
  if(private_includes)
    message(FATAL_ERROR "an installed header includes an implementation library: ${header}: ${private_includes}")
  endif()
endforeach()

if(VOOM_PYTHON_EXECUTABLE)
  set(site ${PREFIX}/${VOOM_PYTHON_INSTALL_DIR})
  if(NOT EXISTS ${site}/voom/__init__.py)
    message(FATAL_ERROR "the install has no Python package in ${site}/voom")
  endif()
  file(MAKE_DIRECTORY ${WORK_DIR}/python_cwd)
  # -s: no user site-packages; the working directory holds nothing importable.
  execute_process(COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${site} PYTHONDONTWRITEBYTECODE=1
                          ${VOOM_PYTHON_EXECUTABLE} -s -c
                          "import voom, sys; s = voom.System(sys.argv[1], objects=False); print(voom.__file__, s.camera['width'])"
                          ${PREFIX}/share/voom/config/tum1.yaml
                  WORKING_DIRECTORY ${WORK_DIR}/python_cwd
                  RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT code EQUAL 0)
    message(FATAL_ERROR "import voom from the installed package failed (${code}):\n${out}\n${err}")
  endif()
  string(FIND "${out}" "${site}/voom/__init__.py" from_prefix)
  if(from_prefix EQUAL -1 OR NOT out MATCHES " 640")
    message(FATAL_ERROR "import voom did not load the installed package: ${out}")
  endif()
  message(STATUS "import voom (installed): ${out}")
endif()

# The consumer sees the prefix only: no package registry, no path into this project.
run_step("configure the example" ${CMAKE_COMMAND} -S ${VOOM_SOURCE_DIR}/examples/run_sequence -B ${WORK_DIR}/build
  -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE} -DCMAKE_PREFIX_PATH=${PREFIX}
  -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF -DCMAKE_FIND_PACKAGE_NO_PACKAGE_REGISTRY=ON)
file(READ ${WORK_DIR}/build/CMakeCache.txt cache)
string(REGEX MATCH "voom_DIR:PATH=[^\n]*" voom_dir "${cache}")
string(FIND "${voom_dir}" "${PREFIX}" in_prefix)
if(in_prefix EQUAL -1)
  message(FATAL_ERROR "find_package(voom) did not find the installed package: ${voom_dir}")
endif()
run_step("build the example" ${CMAKE_COMMAND} --build ${WORK_DIR}/build -j2)

run_step("voom synth (installed binary)" ${PREFIX}/bin/voom synth --out ${WORK_DIR}/seq --preset easy --frames 20
  --seed 4)
# `voom export` / `voom compare` run the installed libexec/voom/voom-export (src/cli/commands.h).
run_step("voom export --help (installed binary)" ${PREFIX}/bin/voom export --help)
if(NOT STEP_OUTPUT MATCHES "Usage: voom export" OR NOT STEP_OUTPUT MATCHES "--map")
  message(FATAL_ERROR "the installed voom export printed no export help:\n${STEP_OUTPUT}")
endif()
run_step("run the example" ${WORK_DIR}/build/run_sequence ${WORK_DIR}/seq)
string(REGEX MATCHALL "[0-9.]+ ok [-0-9.]+ [-0-9.]+ [-0-9.]+" tracked_lines "${STEP_OUTPUT}")
list(LENGTH tracked_lines tracked)
if(NOT tracked EQUAL 20 OR NOT STEP_OUTPUT MATCHES "tracked 20 of 20 frames")
  message(FATAL_ERROR "the example tracked ${tracked} of 20 frames:\n${STEP_OUTPUT}")
endif()
message(STATUS "example output (last line): tracked 20 of 20 frames")
