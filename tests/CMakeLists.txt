find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(hgg_tests
  test_topology.cpp
  test_readers.cpp
  test_bad_input.cpp
  test_generic.cpp
  test_preprocess.cpp
  test_cli.cpp
  test_maps.cpp
  test_model.cpp
  test_cli_model.cpp
  test_experiment.cpp
  test_stream.cpp
)
target_link_libraries(hgg_tests PRIVATE hgg hgg_cli GTest::gtest GTest::gtest_main)
target_compile_definitions(hgg_tests PRIVATE HGG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# src/detail/fault_injection.h: the hooks the failure tests pull.
target_include_directories(hgg_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
# The test code itself is not hot; the library it calls keeps its own -O3.
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  target_compile_options(hgg_tests PRIVATE -O1)
endif()
gtest_discover_tests(hgg_tests DISCOVERY_TIMEOUT 60)

# hgg experiment under mpirun on the real data: three ranks write what one process writes, and a
# killed rank's run completes with --resume (tests/mpi_experiment.py). Not under the sanitizers:
# Open MPI's own allocations would be reported as leaks.
if(HGG_MPI AND NOT HGG_SANITIZE)
  add_test(NAME mpi_experiment
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mpi_experiment.py $<TARGET_FILE:hgg_tool>
      ${MPIEXEC_EXECUTABLE})
  set_tests_properties(mpi_experiment PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

# The probes' seed ledger (experiments/probes/inner_paired.py --first-seed fresh, --record) against
# a stand-in for inner_dtw, and the committed ledger read by the probe's own reader.
add_test(NAME probe_ledger COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/probe_ledger.py)
set_tests_properties(probe_ledger PROPERTIES TIMEOUT 120)
