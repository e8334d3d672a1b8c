# Installation, the exported CMake package and the Debian packages (included from the
# top-level CMakeLists.txt).
#
#   cmake --install build --prefix /opt/voom     # bin/voom, lib/libvoom_*.a, include/voom/, lib/cmake/voom/,
#                                                 # lib/python3/dist-packages/voom/ (python/CMakeLists.txt)
#   cd build && cpack -G DEB                      # voom_<v>_<arch>.deb and voom-dev_<v>_<arch>.deb
#
# A consumer: find_package(voom) then target_link_libraries(app PRIVATE voom::voom) (see
# examples/). voom::voom is the SLAM library, voom::System and the modules below it, plus
# the evaluation module; export/ (PCL, OctoMap, Open3D), viewer/ (EGL) and synth/ are used by
# the `voom` binary only and are not installed as libraries, so a consumer needs none of
# their packages.
include(CMakePackageConfigHelpers)

set(VOOM_INSTALLED_MODULES core io features objects map tracking mapping system eval)
set(VOOM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/voom)

set(_voom_module_targets)
foreach(module IN LISTS VOOM_INSTALLED_MODULES)
  set_target_properties(voom_${module} PROPERTIES EXPORT_NAME ${module})
  list(APPEND _voom_module_targets voom_${module})
endforeach()

# The one target users link: everything above.
add_library(voom_library INTERFACE)
set_target_properties(voom_library PROPERTIES EXPORT_NAME voom)
target_link_libraries(voom_library INTERFACE voom_system voom_eval)
add_library(voom::voom ALIAS voom_library)

install(TARGETS ${_voom_module_targets} voom_library EXPORT voomTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS voom RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(TARGETS voom-export RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/voom COMPONENT runtime)

# Public headers of the installed modules (implementation headers, such as the optimisers'
# Ceres residuals, live in src/ and are not installed).
install(FILES include/voom/system.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/voom COMPONENT dev)
foreach(module IN ITEMS core io features objects map tracking mapping eval)
  install(DIRECTORY include/voom/${module} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/voom COMPONENT dev
    FILES_MATCHING PATTERN "*.h")
endforeach()

# Camera files (TUM fr1/2/3, synthetic) for `voom run --config`.
install(DIRECTORY config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/voom/config COMPONENT runtime
  FILES_MATCHING PATTERN "*.yaml")

install(EXPORT voomTargets NAMESPACE voom:: DESTINATION ${VOOM_CMAKE_DIR} COMPONENT dev)
configure_package_config_file(cmake/voomConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/voomConfig.cmake
  INSTALL_DESTINATION ${VOOM_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/voomConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/voomConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/voomConfigVersion.cmake
  DESTINATION ${VOOM_CMAKE_DIR} COMPONENT dev)

# Debian packages: `voom` (the binary and camera files; its shared-library dependencies found
# by dpkg-shlibdeps) and `voom-dev` (static libraries, headers, CMake package; it depends on
# the -dev packages find_package(voom) finds).
set(CPACK_PACKAGE_NAME voom)
set(CPACK_PACKAGE_VENDOR "voom")
set(CPACK_PACKAGE_CONTACT "voom maintainers <voom@localhost>")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME voom)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
# Loaded at run time through libglvnd, so dpkg-shlibdeps cannot see them: the Mesa EGL
# vendor library and drivers `voom render` draws with (surfaceless, no display).
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS "libegl-mesa0, libgl1-mesa-dri")
# The Python module (python/, in /usr/lib/python3/dist-packages/voom): an extension built for
# one Python minor version, which imports numpy.
if(VOOM_PYTHON_BUILT)
  string(APPEND CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS ", ${VOOM_PYTHON_DEB_DEPENDS}")
endif()
# First line: the synopsis (no CPACK_PACKAGE_DESCRIPTION_SUMMARY, which CPack would put above
# both packages' own).
set(CPACK_DEBIAN_RUNTIME_DESCRIPTION "RGB-D object SLAM (VOOM) with map export
voom tracks and maps RGB-D sequences with ORB map points and ellipsoid objects, saves the map, \
exports clouds, OctoMaps and meshes, renders snapshots headless and evaluates trajectories. \
The Python module voom (import voom) gives the same with numpy arrays.")
set(CPACK_DEBIAN_DEV_PACKAGE_NAME voom-dev)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
  "libeigen3-dev, libopencv-dev, libceres-dev, nlohmann-json3-dev, libspdlog-dev, libdeflate-dev")
set(CPACK_DEBIAN_DEV_DESCRIPTION "voom RGB-D object SLAM as a C++ library (static, CMake package)
voom::System (include/voom/system.h) for programs that embed RGB-D object SLAM: \
find_package(voom) and link the target voom::voom.")
include(CPack)
