# libFuzzer targets (-DVOOM_FUZZ=ON with clang++; off by default). Each target builds the
# few voom sources it fuzzes with -fsanitize=fuzzer,address,undefined; the libraries
# below them (OpenCV, nlohmann-json, cereal headers aside) are not instrumented.
# bench/fuzz.sh configures, seeds and runs them.
set(VOOM_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -g -O1)
set(VOOM_FUZZ_LINK -fsanitize=fuzzer,address,undefined)

# voom_core / voom_io instrumented when fuzzing: the readers live there.
target_compile_options(voom_core PRIVATE ${VOOM_FUZZ_FLAGS})
target_compile_options(voom_io PRIVATE ${VOOM_FUZZ_FLAGS})

function(voom_fuzz_target name)
  add_executable(${name} ${CMAKE_CURRENT_LIST_DIR}/${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_LIST_DIR} ${PROJECT_SOURCE_DIR}/include)
  target_compile_options(${name} PRIVATE ${VOOM_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE ${VOOM_FUZZ_LINK})
  target_link_libraries(${name} PRIVATE voom_io)
endfunction()

voom_fuzz_target(fuzz_detections)
voom_fuzz_target(fuzz_camera_yaml)
voom_fuzz_target(fuzz_tum_lists)
# The map reader and the PLY reader build from their own sources, without the rest of
# their modules (features, objects, EGL).
voom_fuzz_target(fuzz_map_file ${PROJECT_SOURCE_DIR}/src/map/map_file.cpp)
voom_fuzz_target(fuzz_ply ${PROJECT_SOURCE_DIR}/viewer/ply_reader.cpp)

