find_package(GTest REQUIRED)
include(GoogleTest)

set(VOOM_DATA_DIR_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data")
if(DEFINED ENV{VOOM_DATA_DIR})
  set(VOOM_DATA_DIR_DEFAULT "$ENV{VOOM_DATA_DIR}")
endif()

add_library(voom_test_support STATIC support/test_support.cpp)
target_include_directories(voom_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(voom_test_support PUBLIC voom_core GTest::gtest)
target_compile_definitions(voom_test_support PRIVATE
  VOOM_DEFAULT_DATA_DIR="${VOOM_DATA_DIR_DEFAULT}"
  VOOM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VOOM_BINARY_DIR="${PROJECT_BINARY_DIR}")

# One test executable per module folder: tests/<module>/*.cpp -> test_<module>.
# voom_test(module libs... [HEAVY Suite.Test...]): the HEAVY tests get the ctest label
# `heavy_e2e` (see the cli tests below); every ctest run includes them unless told
# `-LE heavy_e2e`.
function(voom_test module)
  cmake_parse_arguments(_vt "" "" "HEAVY" ${ARGN})
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  if(NOT _srcs)
    return()
  endif()
  add_executable(test_${module} ${_srcs})
  target_link_libraries(test_${module} PRIVATE voom_test_support GTest::gtest_main ${_vt_UNPARSED_ARGUMENTS})
  add_dependencies(test_${module} voom)
  if(_vt_HEAVY)
    # Discovered twice: the heavy tests with the label, all the others without it.
    list(JOIN _vt_HEAVY ":" _heavy)
    gtest_discover_tests(test_${module} DISCOVERY_MODE PRE_TEST TEST_FILTER "${_heavy}"
      TEST_LIST test_${module}_HEAVY_TESTS
      PROPERTIES ENVIRONMENT "VOOM_BINARY=$<TARGET_FILE:voom>" LABELS heavy_e2e)
    gtest_discover_tests(test_${module} DISCOVERY_MODE PRE_TEST TEST_FILTER "-${_heavy}"
      PROPERTIES ENVIRONMENT "VOOM_BINARY=$<TARGET_FILE:voom>")
  else()
    gtest_discover_tests(test_${module} DISCOVERY_MODE PRE_TEST
      PROPERTIES ENVIRONMENT "VOOM_BINARY=$<TARGET_FILE:voom>")
  endif()
endfunction()

voom_test(core voom_core opencv_calib3d)
# zlib: the PNG decoder test's reference encoder (independent of the libdeflate under test).
find_package(ZLIB REQUIRED)
voom_test(io voom_io ZLIB::ZLIB)
voom_test(eval voom_eval)
voom_test(objects voom_objects)
voom_test(features voom_features voom_io)  # io: real TUM frames in the tests
voom_test(map voom_map)
voom_test(tracking voom_tracking)
# src/tracking/reprojection_residuals.h: the residuals' Jacobians are checked numerically.
target_include_directories(test_tracking PRIVATE ${PROJECT_SOURCE_DIR}/src)
voom_test(mapping voom_mapping)
voom_test(synth voom_synth opencv_features2d)
voom_test(export voom_export voom_synth)  # synth: ground-truth surfaces of the synthetic scene
voom_test(viewer voom_viewer voom_eval)
# heavy_e2e: the README's synthetic examples (the full 300-frame `voom synth --preset easy`
# and run, then eval / export / compare / render on them), the accuracy runs of whole real
# sequences (feature-count perturbations: six runs; the 150- and 400-frame runs with objects),
# the two revisit coupling tests (a revisit sequence and two runs of it each) and the real-image
# revisit (tum_fr1_rpy_0_150 there and back at the full rate, six runs).
# Only .ci/run's ASan+UBSan stage leaves them out (`ctest -LE heavy_e2e`), after the Release
# run of scripts/test.sh has passed them: under ASan they were a third of that stage's CPU
# time (README, "Sanitizers"). What they run stays under ASan there through the other tests:
# the README's real-data examples (`voom run` with objects, export, render on the real chunk),
# the synthetic end-to-end runs, and the synth, export, compare, eval and render CLI tests.
# No unit, bad-input, map-integrity or fuzz-regression test is heavy.
voom_test(cli voom_io voom_eval voom_map opencv_imgcodecs opencv_imgproc
  HEAVY ReadmeExamples.SyntheticExamplesRunAsDocumented
        RunEndToEnd.RealChunkIsRobustToFeatureCount
        RunEndToEnd.SecondRealChunkIsRobustToFeatureCount
        RunEndToEnd.RollingShutterSyntheticNeedsTheShearsTranslation
        RunEndToEnd.RealSequencesWithObjectsTrackEveryFrame
        RunEndToEnd.RealImageRevisitObjectsHoldWherePointsDrift
        RevisitCoupling.ObjectGuidanceRecoversTheOldPointsWhenPointTrackingIsStarved
        RevisitCoupling.ObjectGuidedFusionInMappingCorrectsTheDriftOfTheRevisit)
voom_test(system voom_system opencv_imgcodecs opencv_imgproc)
# src/system/system_test_access.h: fault injection into the System's threads.
target_include_directories(test_system PRIVATE ${PROJECT_SOURCE_DIR}/src)

# The installed package: `cmake --install` into a temporary prefix, then examples/ configured
# with find_package(voom), built and run on a short synthetic sequence made by the installed
# binary (tests/install/consumer_test.cmake; ~30 s, most of it compiling the example). With the
# Python module built, also `import voom` from the installed dist-packages folder.
set(_install_python_args)
if(VOOM_PYTHON_BUILT)
  set(_install_python_args -DVOOM_PYTHON_EXECUTABLE=${VOOM_PYTHON_EXECUTABLE}
                           -DVOOM_PYTHON_INSTALL_DIR=${VOOM_PYTHON_INSTALL_DIR})
endif()
add_test(NAME install.ExampleConsumerBuildsAgainstTheInstalledPackage
  COMMAND ${CMAKE_COMMAND} -DVOOM_BUILD_DIR=${PROJECT_BINARY_DIR} -DVOOM_SOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${PROJECT_BINARY_DIR}/test_tmp/install_consumer -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}
          ${_install_python_args}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/install/consumer_test.cmake)
set_tests_properties(install.ExampleConsumerBuildsAgainstTheInstalledPackage PROPERTIES TIMEOUT 600)

# The Python module (python/): pytest on tests/python/ with the build's package first on
# PYTHONPATH, the interpreter it was built for and the built binary (synthetic sequences,
# `voom run` / `voom eval` to compare against). ~20 s.
if(VOOM_PYTHON_BUILT)
  add_test(NAME python.pytest
    COMMAND ${VOOM_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
            --basetemp=${PROJECT_BINARY_DIR}/test_tmp/python ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python.pytest PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${VOOM_PYTHON_BUILD_DIR};PYTHONDONTWRITEBYTECODE=1;VOOM_BINARY=$<TARGET_FILE:voom>;VOOM_DATA_DIR=${VOOM_DATA_DIR_DEFAULT}")
endif()

# Static checks of the source tree (tests/static/, a fraction of a second each): no module
# includes or links a module of its own or a higher layer (README, "Library: voom::System"), and libraries
# kept behind one module stay there; every configuration key is read by the code.
find_program(VOOM_STATIC_CHECK_PYTHON NAMES python3)
if(VOOM_STATIC_CHECK_PYTHON)
  add_test(NAME static.ModuleLayering
    COMMAND ${VOOM_STATIC_CHECK_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/static/check_layers.py ${PROJECT_SOURCE_DIR})
  add_test(NAME static.EveryConfigKeyIsRead
    COMMAND ${VOOM_STATIC_CHECK_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/static/check_config_keys.py ${PROJECT_SOURCE_DIR})
endif()
# The sanitizer stage of .ci/run: its classifier of LeakSanitizer's tracer crash against real
# reports, and its ctest wrapper (rerun once after that crash, fail on anything else) on a
# toy ctest project.
add_test(NAME static.LsanTracerCrashIsTheOnlyReportRerun
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/static/check_lsan_tracer_crash.sh ${PROJECT_SOURCE_DIR})
add_test(NAME static.SanitizerStageRerunsOnlyATracerCrash
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/static/check_asan_ctest_rerun.sh ${PROJECT_SOURCE_DIR})
