# Included from the top-level CMakeLists.txt after voom_export is defined.
# PCL, OctoMap and Open3D are linked here and nowhere else.
