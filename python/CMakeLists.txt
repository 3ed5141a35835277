# The Python package `swept` (pybind11 over the C++ library and the service client), for Debian's
# /usr/bin/python3. Build tree: build/python/swept/ (PYTHONPATH=build/python); installed with
# `cmake --install build [--component python]` into SWEPT_PYTHON_INSTALL_DIR under the prefix.
#
# The `python3` first on PATH may be another interpreter (pyenv) without Debian's NumPy: CMake is
# pointed at /usr/bin/python3 unless Python3_EXECUTABLE is given.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python the swept package is built for")
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "swept: Python 3 development files or pybind11 not found; the Python package is not built")
  return()
endif()
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy" RESULT_VARIABLE swept_numpy_missing OUTPUT_QUIET ERROR_QUIET)
if(swept_numpy_missing)
  message(STATUS "swept: ${Python3_EXECUTABLE} has no NumPy; the Python package is not built")
  return()
endif()

set(SWEPT_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/swept)
set(SWEPT_PYTHON_INSTALL_DIR lib/python3.${Python3_VERSION_MINOR}/dist-packages CACHE STRING
    "Where `cmake --install` puts the swept package, relative to the prefix (Debian's python3 searches /usr/local/lib/python3.X/dist-packages)")

set(swept_py_sources src/module.cpp src/bind_robot.cpp src/bind_net.cpp src/bind_exact.cpp)
set(swept_py_libs swept_plan swept_exact swept_core)
if(TARGET swept_vk)
  list(APPEND swept_py_libs swept_vk)
endif()
if(TARGET swept_client)
  list(APPEND swept_py_sources src/bind_client.cpp)
  list(APPEND swept_py_libs swept_client)
  # A static library linked into a shared module must be position-independent.
  # swept_messages is swept_client's (core's DDS-free message helpers); without -fPIC the Asan build's
  # link of the module fails on its relocations.
  set_target_properties(swept_client swept_messages PROPERTIES POSITION_INDEPENDENT_CODE ON)
endif()

# NO_EXTRAS: no LTO (the static libraries are not LTO objects; it only slowed the link) and no strip.
pybind11_add_module(swept_python MODULE NO_EXTRAS ${swept_py_sources})
target_link_libraries(swept_python PRIVATE ${swept_py_libs})
target_include_directories(swept_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(swept_python PRIVATE
  $<$<TARGET_EXISTS:swept_vk>:SWEPT_PY_HAVE_VK=1> $<$<TARGET_EXISTS:swept_client>:SWEPT_PY_HAVE_CLIENT=1>)
set_target_properties(swept_python PROPERTIES
  OUTPUT_NAME _swept
  LIBRARY_OUTPUT_DIRECTORY ${SWEPT_PYTHON_PACKAGE_DIR})

# The pure-Python part and the stubs, copied beside the extension so that the build tree is an
# importable package.
set(swept_py_files __init__.py __init__.pyi py.typed)
foreach(f ${swept_py_files})
  add_custom_command(OUTPUT ${SWEPT_PYTHON_PACKAGE_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/swept/${f} ${SWEPT_PYTHON_PACKAGE_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/swept/${f})
  list(APPEND swept_py_outputs ${SWEPT_PYTHON_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(swept_python_files ALL DEPENDS ${swept_py_outputs})
add_dependencies(swept_python swept_python_files)

install(TARGETS swept_python LIBRARY DESTINATION ${SWEPT_PYTHON_INSTALL_DIR}/swept COMPONENT python)
install(FILES ${swept_py_outputs} DESTINATION ${SWEPT_PYTHON_INSTALL_DIR}/swept COMPONENT python)

# Tests: pytest through ctest, loopback DDS for the client test (run_isolated.sh, as the C++
# integration test), and the examples.
set(swept_py_env
  PYTHONPATH=${CMAKE_BINARY_DIR}/python
  SWEPT_ASSETS_DIR=${SWEPT_ASSETS_DIR}
  SWEPT_BIN_DIR=${CMAKE_BINARY_DIR}/bin
  SWEPT_SOURCE_DIR=${CMAKE_SOURCE_DIR}
  PYTHONDONTWRITEBYTECODE=1
  MPLBACKEND=Agg)
# Under the Asan build type the module is instrumented, and Python itself is not: the sanitizer
# runtimes must be loaded first (LD_PRELOAD), and the interpreter's own never-freed allocations are
# not ours to report.
if(CMAKE_BUILD_TYPE STREQUAL "Asan")
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE swept_libasan OUTPUT_STRIP_TRAILING_WHITESPACE)
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libubsan.so OUTPUT_VARIABLE swept_libubsan OUTPUT_STRIP_TRAILING_WHITESPACE)
  list(APPEND swept_py_env "LD_PRELOAD=${swept_libasan}:${swept_libubsan}" ASAN_OPTIONS=detect_leaks=0)
endif()
# -p no:cacheprovider: no .pytest_cache in the source tree.
set(swept_pytest ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider)
add_test(NAME python_bindings
  COMMAND ${swept_pytest} ${CMAKE_SOURCE_DIR}/tests/python --ignore=${CMAKE_SOURCE_DIR}/tests/python/test_client.py
          --ignore=${CMAKE_SOURCE_DIR}/tests/python/test_examples.py)
set_tests_properties(python_bindings PROPERTIES ENVIRONMENT "${swept_py_env}" TIMEOUT 300)
if(TARGET sweptd)
  set(swept_isolated ${CMAKE_SOURCE_DIR}/tests/integration/run_isolated.sh)
  add_test(NAME python_client
    COMMAND ${swept_isolated} ${swept_pytest} ${CMAKE_SOURCE_DIR}/tests/python/test_client.py)
  add_test(NAME python_examples
    COMMAND ${swept_isolated} ${swept_pytest} ${CMAKE_SOURCE_DIR}/tests/python/test_examples.py)
  set_tests_properties(python_client python_examples PROPERTIES ENVIRONMENT "${swept_py_env};SWEPT_OUT_DIR=${CMAKE_BINARY_DIR}/python-out" TIMEOUT 300)
endif()
# The package as `cmake --install` lays it out, imported from a scratch prefix.
add_test(NAME python_install
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DPREFIX=${CMAKE_BINARY_DIR}/python-install-test
          -DPYTHON=${Python3_EXECUTABLE} -DSUBDIR=${SWEPT_PYTHON_INSTALL_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake)
set_tests_properties(python_install PROPERTIES ENVIRONMENT "${swept_py_env}")
