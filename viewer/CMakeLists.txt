# Included from the top-level CMakeLists.txt after voom_viewer is defined.
# EGL and OpenGL are linked here and nowhere else.
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
target_link_libraries(voom_viewer PUBLIC opencv_core opencv_imgcodecs PRIVATE OpenGL::EGL OpenGL::OpenGL)
