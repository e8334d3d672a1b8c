# A program that embeds voom: runs a TUM-layout sequence through voom::System and prints the
# camera poses. Built against an installed voom:
#   cmake -S examples/run_sequence -B build-example -DCMAKE_PREFIX_PATH=/opt/voom   # (or /usr from voom-dev)
#   cmake --build build-example && build-example/run_sequence SEQUENCE_DIR
cmake_minimum_required(VERSION 3.16)
project(voom_example_run_sequence LANGUAGES CXX)

find_package(voom 0.1 REQUIRED)

add_executable(run_sequence main.cpp)
target_link_libraries(run_sequence PRIVATE voom::voom)
