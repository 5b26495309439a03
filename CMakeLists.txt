cmake_minimum_required(VERSION 3.25)
project(hgg VERSION 0.1.0 LANGUAGES CXX)

# Release with -O3 unless the caller chose otherwise: the growing grids are compute-bound.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(HGG_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
option(HGG_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HGG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HGG_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/" ON)
option(HGG_BUILD_PYTHON "Build the Python module (python/, pybind11)" ON)
option(HGG_FUZZ "Build the libFuzzer targets in fuzz/ (clang; implies HGG_SANITIZE)" OFF)
option(HGG_MPI "hgg experiment shares its jobs among the processes of mpirun or srun (Open MPI)" ON)

if(HGG_NATIVE)
  add_compile_options(-march=native)
endif()
if(HGG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "HGG_FUZZ=ON needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  set(HGG_SANITIZE ON)
  # Coverage for the fuzzer in every object; the fuzz targets alone link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
  add_link_options(-fsanitize=fuzzer-no-link)
endif()
if(HGG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # The portable kernels' 16-lane vector types cross only internal functions, never an ABI.
  add_compile_options(-Wno-psabi)
endif()
# No fused multiply-add contraction: every float result is then fixed by the source, the same with
# or without FMA hardware, and the vectorised kernels match their scalar references bit for bit.
add_compile_options(-ffp-contract=off)

include(GNUInstallDirs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED)
if(HGG_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # MPI's C interface only: no C++ bindings library
  find_package(MPI REQUIRED COMPONENTS CXX)
endif()

# The library in three layers. Each uses only the layers before it in this file, and only the
# IO and experiment layers touch files: the algorithms take and return arrays. The check_layers
# test enforces both rules on the sources and headers named here.
set(HGG_CORE_SOURCES  # algorithms: no file access, no IO, no experiments
  src/skeleton.cpp src/dataset.cpp src/preprocess.cpp src/map.cpp src/growing_grid.cpp src/som.cpp
  src/ordered_vector.cpp src/labeller.cpp src/activity_pyramid.cpp src/pipeline.cpp src/stream.cpp
  src/trajectory.cpp src/eval.cpp src/readout.cpp src/baselines.cpp)
set(HGG_CORE_HEADERS
  include/hgg/skeleton.h include/hgg/dataset.h include/hgg/preprocess.h include/hgg/map.h
  include/hgg/map_layer.h include/hgg/growing_grid.h include/hgg/som.h include/hgg/ordered_vector.h
  include/hgg/labeller.h
  include/hgg/pipeline.h include/hgg/eval.h include/hgg/readout.h include/hgg/activity_pyramid.h
  include/hgg/baselines.h include/hgg/random.h include/hgg/stream.h include/hgg/trajectory.h src/detail/fault_injection.h
  src/float_env.h src/enum_names.h src/detail/team.h src/detail/fold_kernels.h src/simd/simd.h
  src/simd/portable.h
  src/simd/avx512.h)
set(HGG_IO_SOURCES  # files and formats: datasets, topologies, splits, models, parameters, JSON
  src/io_text.cpp src/io_topologies.cpp src/io_topology.cpp src/io_msr.cpp src/io_utkinect.cpp
  src/io_florence.cpp src/io_generic.cpp src/io_arrays.cpp src/io_registry.cpp src/io_split.cpp
  src/io_json.cpp src/io_config.cpp src/io_model.cpp)
set(HGG_IO_HEADERS include/hgg/io.h include/hgg/model_io.h include/hgg/config.h src/io_text.h)
set(HGG_EXPERIMENT_SOURCES src/experiment.cpp src/report.cpp)  # experiments and their reports

add_library(hgg_core ${HGG_CORE_SOURCES})
target_include_directories(hgg_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(hgg_core PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json
  OpenMP::OpenMP_CXX)
add_library(hgg_io ${HGG_IO_SOURCES})
target_link_libraries(hgg_io PUBLIC hgg_core)
add_library(hgg_experiment ${HGG_EXPERIMENT_SOURCES})
target_link_libraries(hgg_experiment PUBLIC hgg_io)
# `hgg`: the whole library, for the CLI, the Python module, the tests and the benchmarks.
add_library(hgg INTERFACE)
target_link_libraries(hgg INTERFACE hgg_experiment)
# find_data_root's last fallback: the datasets beside the source tree.
set_source_files_properties(src/io_registry.cpp TARGET_DIRECTORY hgg_io PROPERTIES
  COMPILE_DEFINITIONS HGG_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# The CLI is a library too, so tests can run every subcommand in-process.
add_library(hgg_cli tools/cli.cpp tools/cli_inspect.cpp tools/cli_convert.cpp tools/cli_preprocess.cpp
  tools/cli_split.cpp tools/cli_train.cpp tools/cli_eval.cpp tools/cli_predict.cpp tools/cli_stream.cpp
  tools/cli_experiment.cpp tools/mpi_dealer.cpp)
target_include_directories(hgg_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(hgg_cli PUBLIC hgg CLI11::CLI11)
if(HGG_MPI)  # only tools/mpi_dealer.cpp calls MPI; the library never does
  target_compile_definitions(hgg_cli PRIVATE HGG_WITH_MPI)
  target_link_libraries(hgg_cli PRIVATE MPI::MPI_CXX)
endif()
# The shipped experiments/ beside the source tree, for `hgg experiment NAME`.
target_compile_definitions(hgg_cli PRIVATE HGG_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  HGG_VERSION="${PROJECT_VERSION}")
# Nothing in the CLI is hot (the library is): -O1 halves the compile time of its CLI11-heavy files.
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  target_compile_options(hgg_cli PRIVATE -O1)
endif()

add_executable(hgg_tool tools/main.cpp)
set_target_properties(hgg_tool PROPERTIES OUTPUT_NAME hgg)
target_link_libraries(hgg_tool PRIVATE hgg_cli)

# Installation: the libraries, their headers, the CLI, and what another project needs to use
# them: find_package(hgg) (hgg::hgg, or hgg::hgg_core / hgg_io / hgg_experiment alone) or
# pkg-config (hgg.pc). tests/consumer is such a project; the install_and_consume test builds it.
install(TARGETS hgg_core hgg_io hgg_experiment hgg EXPORT hggTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS hgg_tool RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/hgg DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT hggTargets NAMESPACE hgg:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hgg)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/hggConfig.cmake.in ${CMAKE_BINARY_DIR}/hggConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hgg)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/hggConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/hggConfig.cmake ${CMAKE_BINARY_DIR}/hggConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hgg)
# hgg.pc finds its prefix from where it lies, so that `cmake --install --prefix` anywhere works.
file(RELATIVE_PATH HGG_PC_TO_PREFIX "${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig"
  "${CMAKE_INSTALL_PREFIX}")
configure_file(cmake/hgg.pc.in ${CMAKE_BINARY_DIR}/hgg.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/hgg.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

if(HGG_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

if(HGG_BUILD_PYTHON)
  # The module goes into a shared object: the library must be position-independent.
  set_target_properties(hgg_core hgg_io hgg_experiment PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # Debian's interpreter, where install-deps.sh puts numpy, unless the caller names another (a
  # pyenv or venv python found first on PATH would lack the apt-installed packages).
  if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(PYTHON_EXECUTABLE /usr/bin/python3)
  endif()
  if(HGG_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(python)
endif()

if(HGG_FUZZ)
  add_subdirectory(fuzz)
endif()

if(HGG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  # Install into a scratch prefix, then build tests/consumer against it with find_package and
  # with pkg-config (not under the sanitizers: the consumer would need their runtime flags).
  if(NOT HGG_SANITIZE)
    add_test(NAME install_and_consume
      COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}
        -DCXX=${CMAKE_CXX_COMPILER} -DVERSION=${PROJECT_VERSION}
        -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/consumer/run.cmake)
  endif()
  # The layers' rules, on the very files the targets above are built from.
  add_test(NAME check_layers
    COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}
      "-DCORE=${HGG_CORE_SOURCES};${HGG_CORE_HEADERS}" "-DIO=${HGG_IO_SOURCES};${HGG_IO_HEADERS}"
      -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_layers.cmake)
endif()
