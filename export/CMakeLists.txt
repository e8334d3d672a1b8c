# Included from the top-level CMakeLists.txt after voom_export is defined.
# PCL, OctoMap and Open3D are linked here and nowhere else, all PRIVATE: their include
# paths (VTK, Boost, Open3D's bundled headers) must not leak into other targets. The
# public headers in include/voom/export/ use only Eigen and the standard library.
# PCL's io component lists VTK as optional; finding VTK drags in Qt and MPI (which fails
# here: MPI wants the C language) and we use none of PCL's VTK-based I/O.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK TRUE)
find_package(PCL 1.10 REQUIRED COMPONENTS common io filters kdtree search features registration)
unset(CMAKE_DISABLE_FIND_PACKAGE_VTK)
# voom compare searches FLANN's KD-tree (PCL's backend) directly; FLANN's headers call
# into lz4 (index serialisation), which PCL's targets do not put on the link line.
find_library(VOOM_LZ4_LIBRARY lz4 REQUIRED)
find_package(octomap REQUIRED)
find_package(Open3D REQUIRED)
# Open3D and OctoMap parallelise with OpenMP; export sets their thread count.
find_package(OpenMP REQUIRED COMPONENTS CXX)

target_include_directories(voom_export SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OCTOMAP_INCLUDE_DIRS})
target_compile_definitions(voom_export PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(voom_export PRIVATE
  ${PCL_COMMON_LIBRARIES} ${PCL_IO_LIBRARIES} ${PCL_FILTERS_LIBRARIES}
  ${PCL_KDTREE_LIBRARIES} ${PCL_SEARCH_LIBRARIES} ${PCL_FEATURES_LIBRARIES} ${PCL_REGISTRATION_LIBRARIES}
  ${VOOM_LZ4_LIBRARY} ${OCTOMAP_LIBRARIES} Open3D::Open3D OpenMP::OpenMP_CXX)
