# The Python module `voom` (pybind11): a package folder voom/ holding __init__.py and the
# extension _voom, laid out in the build tree as it is installed, so that
#   PYTHONPATH=build/python /usr/bin/python3 -c "import voom"
# works without installing, and `cmake --install` puts the same folder into
# VOOM_PYTHON_INSTALL_DIR (Debian's dist-packages; the `voom` .deb ships it).
#
# The interpreter is Debian's /usr/bin/python3 unless Python_EXECUTABLE says otherwise: it
# is the one python3-numpy and python3-pytest install into (another python3 first on PATH,
# e.g. a pyenv shim, usually has no numpy).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH
      "Python interpreter the voom module is built and tested for (default: Debian's /usr/bin/python3)")
endif()
find_package(Python 3.7 COMPONENTS Interpreter Development.Module NumPy)
if(Python_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "Python module: not built (needs pybind11-dev, python3-dev and python3-numpy: "
                 "scripts/install-deps.sh; -DVOOM_PYTHON=OFF silences this)")
  set(VOOM_PYTHON_BUILT OFF PARENT_SCOPE)
  return()
endif()
message(STATUS "Python module: ${Python_EXECUTABLE} (${Python_VERSION}), pybind11 ${pybind11_VERSION}")
set(VOOM_PYTHON_BUILT ON PARENT_SCOPE)
set(VOOM_PYTHON_EXECUTABLE ${Python_EXECUTABLE} PARENT_SCOPE)
# The .deb's dependencies for the module (cmake/install.cmake): the interpreter's minor version
# (the extension's ABI) and numpy.
math(EXPR _py_next_minor "${Python_VERSION_MINOR} + 1")
set(VOOM_PYTHON_DEB_DEPENDS "python3 (>= ${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}), \
python3 (<< ${Python_VERSION_MAJOR}.${_py_next_minor}), python3-numpy" PARENT_SCOPE)

# Relative to the install prefix: with CPACK_PACKAGING_INSTALL_PREFIX /usr this is
# /usr/lib/python3/dist-packages, on the default sys.path of Debian's python3.
set(VOOM_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING
    "Where `cmake --install` puts the voom Python package, relative to the prefix")
set(VOOM_PYTHON_INSTALL_DIR ${VOOM_PYTHON_INSTALL_DIR} PARENT_SCOPE)

set(VOOM_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/voom)
set(VOOM_PYTHON_BUILD_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)

# No link-time optimisation (pybind11 adds -flto unless told): the static modules are not
# LTO objects, and the module's own LTO link only adds minutes and warnings.
set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)
pybind11_add_module(voom_python MODULE voom_module.cpp)
target_link_libraries(voom_python PRIVATE voom_system voom_eval)
set_target_properties(voom_python PROPERTIES
  OUTPUT_NAME _voom
  LIBRARY_OUTPUT_DIRECTORY ${VOOM_PYTHON_PACKAGE_DIR})
target_compile_definitions(voom_python PRIVATE VOOM_VERSION="${PROJECT_VERSION}")

# The pure-Python part of the package, copied beside the extension at build time.
set(_py_sources ${CMAKE_CURRENT_SOURCE_DIR}/voom/__init__.py)
set(_py_outputs)
foreach(src IN LISTS _py_sources)
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${VOOM_PYTHON_PACKAGE_DIR}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${VOOM_PYTHON_PACKAGE_DIR}/${name}
    DEPENDS ${src} VERBATIM)
  list(APPEND _py_outputs ${VOOM_PYTHON_PACKAGE_DIR}/${name})
endforeach()
add_custom_target(voom_python_files ALL DEPENDS ${_py_outputs})
add_dependencies(voom_python voom_python_files)

install(TARGETS voom_python LIBRARY DESTINATION ${VOOM_PYTHON_INSTALL_DIR}/voom COMPONENT runtime)
install(FILES ${_py_sources} DESTINATION ${VOOM_PYTHON_INSTALL_DIR}/voom COMPONENT runtime)
