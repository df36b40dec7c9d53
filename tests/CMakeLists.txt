# Tests: one GoogleTest executable per tests/unit/test_*.cpp, discovered by CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

set(LODGRAPH_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The ../shared folder (assets, OCIO configs)")

add_library(lodgraph_testsupport INTERFACE)
target_include_directories(lodgraph_testsupport INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(lodgraph_testsupport INTERFACE
  LODGRAPH_SHARED_DIR="${LODGRAPH_SHARED_DIR}"
  LODGRAPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LODGRAPH_BINARY_DIR="${PROJECT_BINARY_DIR}"
  LODGRAPH_CLI="$<TARGET_FILE:lodgraph_cli>"
  LODGRAPH_TEST_PLUGIN_DIR="${CMAKE_CURRENT_BINARY_DIR}/plugins"
  LODGRAPH_EXAMPLE_PLUGIN_DIR="${PROJECT_BINARY_DIR}/plugins")

# Test-only plugins: test node types (loaded by tests and the CLI) and an ABI-mismatching plugin.
foreach(_pl testnodes bad_abi)
  add_library(lodgraph_test_${_pl} MODULE plugins/${_pl}.cpp)
  target_link_libraries(lodgraph_test_${_pl} PRIVATE lodgraph_graph)
  set_target_properties(lodgraph_test_${_pl} PROPERTIES PREFIX "" OUTPUT_NAME ${_pl}
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/plugins)
endforeach()

file(GLOB LODGRAPH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.cpp)
foreach(_src ${LODGRAPH_TEST_SOURCES})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  target_link_libraries(${_name} PRIVATE lodgraph_allocator lodgraph lodgraph_testsupport GTest::gtest GTest::gtest_main
    embree OpenImageIO::OpenImageIO PkgConfig::OCIO)
  add_dependencies(${_name} lodgraph_cli lodgraph_test_testnodes lodgraph_test_bad_abi)
  foreach(_p ${LODGRAPH_PLUGIN_DIRS})
    if(IS_DIRECTORY ${_p})
      get_filename_component(_pn ${_p} NAME)
      add_dependencies(${_name} lodgraph_plugin_${_pn})
    endif()
  endforeach()
  gtest_discover_tests(${_name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "LODGRAPH_PLUGIN_PATH=")
endforeach()

# CI: every example graph validates against the committed JSON Schema with a third-party validator.
find_path(VALIJSON_INCLUDE valijson/schema.hpp)
if(VALIJSON_INCLUDE)
  add_executable(validate_schema tools/validate_schema.cpp)
  target_include_directories(validate_schema PRIVATE ${VALIJSON_INCLUDE})
  target_link_libraries(validate_schema PRIVATE nlohmann_json::nlohmann_json)
  file(GLOB_RECURSE LODGRAPH_EXAMPLE_GRAPHS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/examples/*.graph.json)
  add_test(NAME examples_validate_against_schema
    COMMAND validate_schema ${PROJECT_SOURCE_DIR}/schemas/graph.schema.json ${LODGRAPH_EXAMPLE_GRAPHS})
endif()

if(LODGRAPH_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# The exported CMake package: install, then find_package(lodgraph) from a consumer project.
# Blender 3.4 loads lodgraph's .vdb (density + color grids) when blender is installed (not in CI).
find_program(LODGRAPH_BLENDER blender)
if(LODGRAPH_BLENDER)
  add_test(NAME blender_loads_vdb COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tools/blender_check_vdb.sh ${LODGRAPH_BLENDER}
    $<TARGET_FILE:lodgraph_cli> ${CMAKE_CURRENT_BINARY_DIR}/blender_check_vdb)
endif()
add_test(NAME install_and_find_package COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_and_find_package PROPERTIES TIMEOUT 900)
