# The Python module: the compiled core hgg/_core next to hgg/__init__.py in <build>/python, so
# that PYTHONPATH=<build>/python imports the package straight from the build tree.
find_package(pybind11 2.6 CONFIG)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "pybind11 not found: run scripts/install-deps.sh (Debian: pybind11-dev "
                      "python3-dev python3-numpy), or configure with -DHGG_BUILD_PYTHON=OFF")
endif()
pybind11_add_module(hgg_python MODULE NO_EXTRAS module.cpp)  # NO_EXTRAS: no LTO pass on glue
set_target_properties(hgg_python PROPERTIES OUTPUT_NAME _core
                                            LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/hgg)
target_link_libraries(hgg_python PRIVATE hgg)
target_compile_definitions(hgg_python PRIVATE HGG_VERSION="${PROJECT_VERSION}")
# Bindings are glue; the library they call keeps its own -O3.
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  target_compile_options(hgg_python PRIVATE -O1)
endif()
configure_file(hgg/__init__.py ${CMAKE_BINARY_DIR}/python/hgg/__init__.py COPYONLY)

if(HGG_BUILD_TESTS)
  foreach(script tests/test_module.py examples/train_and_predict.py)
    get_filename_component(name ${script} NAME_WE)
    # From the project's root, where the default data directory ../shared/datasets is found.
    add_test(NAME python.${name} COMMAND ${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/${script}
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(python.${name} PROPERTIES SKIP_RETURN_CODE 77
                         ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;HGG_CLI=$<TARGET_FILE:hgg_tool>;HGG_EXAMPLE_QUICK=1")
  endforeach()
  # pip install . (pyproject.toml, setup.py) into a scratch virtual environment, offline.
  add_test(NAME python.pip_install
           COMMAND ${PROJECT_SOURCE_DIR}/tests/pip_install.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(python.pip_install PROPERTIES SKIP_RETURN_CODE 77 DEPENDS python.test_module)
  # Every command and code block of README.md and docs/*.md, as written, quickly (HGG_QUICK).
  add_test(NAME docs.commands
           COMMAND ${PYTHON_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/doc_commands.py
                   ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(docs.commands PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()
