# Included from the top-level CMakeLists.txt after voom_viewer is defined.
# EGL and OpenGL are linked here and nowhere else.
