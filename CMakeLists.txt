cmake_minimum_required(VERSION 3.20)
project(lodgraph VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(LODGRAPH_BUILD_TESTS "Build the test suite" ON)
option(LODGRAPH_BUILD_BENCH "Build the Google Benchmark harness (tests/bench)" ON)
option(LODGRAPH_SANITIZE "Build with ASan + UBSan" OFF)
option(LODGRAPH_TBBMALLOC "Link the executables (CLI, tests, benchmarks) with TBB's malloc proxy (see below)" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

if(LODGRAPH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# --- fuzzing (issue 9): libFuzzer targets in tests/fuzz, clang only --------------------------------
# cmake -S . -B build-fuzz -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DLODGRAPH_FUZZ=ON
# Only the code under test is instrumented (coverage + ASan + UBSan; UBSan reports abort, so the
# fuzzer records them as crashes): see tests/fuzz/CMakeLists.txt and tests/fuzz/README.md. Tests and
# benchmarks are not built in a fuzz build.
option(LODGRAPH_FUZZ "Build the libFuzzer targets (tests/fuzz; needs clang)" OFF)
if(LODGRAPH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "LODGRAPH_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(LODGRAPH_BUILD_TESTS OFF CACHE BOOL "" FORCE)
  set(LODGRAPH_BUILD_BENCH OFF CACHE BOOL "" FORCE)
endif()
# --- end fuzzing ---------------------------------------------------------------------------------

include(GNUInstallDirs)

# --- Dependencies (Debian 12 packages). Quirks documented in README. -----------------------------
# TBB (CONFIG) must be found before OpenVDB's FindOpenVDB.cmake.
find_package(TBB CONFIG REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(Boost REQUIRED COMPONENTS iostreams)
find_package(OpenVDB REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
# meshoptimizer: the mesh-only baselines of the evaluation (nodes/eval) and the simplifier benchmark.
find_package(meshoptimizer CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)

# OIIO's exported targets list a non-existent /usr/include/opencv4 include dir: filter it out.
foreach(_t OpenImageIO::OpenImageIO OpenImageIO::OpenImageIO_Util)
  if(TARGET ${_t})
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc)
      list(FILTER _inc EXCLUDE REGEX "opencv4")
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_inc}")
    endif()
  endif()
endforeach()

set(LODGRAPH_PLUGIN_ABI 3)  # 3: Mesh copy-on-write topology (om() / editOm()) and attribute columns; 2: ComputeContext::cachedItem

# --- graph/: the engine and the shared data types (never depends on nodes/) ---------------------
file(GLOB LODGRAPH_GRAPH_SOURCES CONFIGURE_DEPENDS graph/src/*.cpp)
add_library(lodgraph_graph SHARED ${LODGRAPH_GRAPH_SOURCES})
target_include_directories(lodgraph_graph PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/graph/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(lodgraph_graph PUBLIC LODGRAPH_PLUGIN_ABI=${LODGRAPH_PLUGIN_ABI}
  PRIVATE LODGRAPH_VERSION_STRING="${PROJECT_VERSION}")
target_link_libraries(lodgraph_graph
  PUBLIC nlohmann_json::nlohmann_json TBB::tbb OpenMeshCore OpenVDB::openvdb
  PRIVATE PkgConfig::XXHASH ${CMAKE_DL_LIBS})
set_target_properties(lodgraph_graph PROPERTIES OUTPUT_NAME lodgraph_graph VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR})

# --- nodes/: the stages. One header + one source per node; helpers beside them. -----------------
file(GLOB_RECURSE LODGRAPH_NODE_SOURCES CONFIGURE_DEPENDS nodes/*.cpp)
add_library(lodgraph_nodes SHARED ${LODGRAPH_NODE_SOURCES})
target_include_directories(lodgraph_nodes PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/nodes>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lodgraph/nodes>)
target_link_libraries(lodgraph_nodes
  PUBLIC lodgraph_graph
  PRIVATE embree OpenImageIO::OpenImageIO PkgConfig::OCIO PkgConfig::XXHASH meshoptimizer::meshoptimizer)
# The collapse loop and the connectivity builder at -O3 in optimised builds (RelWithDebInfo is -O2): measured
# 6-7% less Simplify time (tests/bench/lodgraph_simplify_once, oak_medium and spot), the same output bytes
# (BM_OutputHash): no fast-math, and without FMA in the baseline target no contraction either. Loops aligned to
# 32 bytes: the collapse loop's time moved by 3-6% with the code layout of unrelated edits to the set-up before it
# (the same loop, the same bytes); aligned, it stays where it was.
set_source_files_properties(nodes/simplify/edge_collapse.cpp graph/src/connectivity.cpp
  PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:Release,RelWithDebInfo>:-O3;-falign-loops=32>")
# tinygltf (libtinygltf-dev) is used header-only: nodes/io/gltf_reader.cpp compiles its implementation.
set_target_properties(lodgraph_nodes PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

add_library(lodgraph INTERFACE)
target_link_libraries(lodgraph INTERFACE lodgraph_graph lodgraph_nodes)
if(LODGRAPH_SANITIZE)
  # Instrumented libraries need the sanitizer runtimes loaded first: consumers of an ASan + UBSan build
  # (find_package(lodgraph) included) link them too.
  target_link_options(lodgraph INTERFACE -fsanitize=address,undefined)
endif()
add_library(lodgraph::lodgraph ALIAS lodgraph)

# --- the executables' allocator ------------------------------------------------------------------
# TBB's scalable allocator replaces malloc/new process-wide (tbbmalloc_proxy), as OpenVDB recommends for its
# tools and as DCC hosts do with theirs (jemalloc, tbbmalloc). glibc's malloc hands every large block back to the
# kernel on free, so each large array a stage allocates (meshes, records, grids: tens of MB per node) is page
# faulted in again on first touch; tbbmalloc keeps and reuses them (Simplify node on a 280k-face tree: the output
# mesh build 63 -> 40 ms, tests/bench/simplify_once.cpp). The libraries themselves do not link it: a host
# application keeps its own allocator. Off with the sanitizers (ASan replaces malloc itself) and for fuzzing.
# `lodgraph --version` names the allocator in use (allocatorName(), from where malloc resolves at run time).
add_library(lodgraph_allocator INTERFACE)
if(LODGRAPH_TBBMALLOC AND NOT LODGRAPH_SANITIZE AND NOT LODGRAPH_FUZZ)
  # --no-as-needed: nothing references the proxy's symbols by name, the linker would drop it otherwise.
  target_link_libraries(lodgraph_allocator INTERFACE "-Wl,--push-state,--no-as-needed" TBB::tbbmalloc_proxy
    "-Wl,--pop-state")
  target_compile_definitions(lodgraph_allocator INTERFACE LODGRAPH_TBBMALLOC=1)
endif()

# --- cli/: the lodgraph executable -----------------------------------------------------------
# The default graphs of `lodgraph lod`, embedded from examples/ (so the binary and the examples
# can never disagree).
set(LODGRAPH_GEN_DIR ${CMAKE_BINARY_DIR}/generated)
file(READ examples/tree/lod.graph.json LODGRAPH_DEFAULT_LOD_GRAPH)
file(READ examples/tree/generate.graph.json LODGRAPH_GENERATE_TREE_GRAPH)
# `lodgraph eval` (issue 8): examples/eval/eval.graph.json when present (the glob re-configures when it appears).
file(GLOB LODGRAPH_EVAL_GRAPH CONFIGURE_DEPENDS examples/eval/eval.graph.json)
if(LODGRAPH_EVAL_GRAPH)
  file(READ examples/eval/eval.graph.json LODGRAPH_DEFAULT_EVAL_GRAPH)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS examples/eval/eval.graph.json)
endif()
configure_file(cli/default_graphs.hpp.in ${LODGRAPH_GEN_DIR}/default_graphs.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS examples/tree/lod.graph.json examples/tree/generate.graph.json)
file(GLOB LODGRAPH_CLI_SOURCES CONFIGURE_DEPENDS cli/*.cpp)
add_executable(lodgraph_cli ${LODGRAPH_CLI_SOURCES})
set_target_properties(lodgraph_cli PROPERTIES OUTPUT_NAME lodgraph
  INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_link_libraries(lodgraph_cli PRIVATE lodgraph_allocator lodgraph CLI11::CLI11)
target_include_directories(lodgraph_cli PRIVATE ${LODGRAPH_GEN_DIR})
target_compile_definitions(lodgraph_cli PRIVATE
  LODGRAPH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# --- examples/plugins: a real plugin node library --------------------------------------------
file(GLOB LODGRAPH_PLUGIN_DIRS LIST_DIRECTORIES true CONFIGURE_DEPENDS examples/plugins/*)
foreach(_dir ${LODGRAPH_PLUGIN_DIRS})
  if(IS_DIRECTORY ${_dir})
    get_filename_component(_name ${_dir} NAME)
    file(GLOB _srcs CONFIGURE_DEPENDS ${_dir}/*.cpp)
    add_library(lodgraph_plugin_${_name} MODULE ${_srcs})
    target_link_libraries(lodgraph_plugin_${_name} PRIVATE lodgraph)
    set_target_properties(lodgraph_plugin_${_name} PROPERTIES PREFIX "" OUTPUT_NAME ${_name}
      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/plugins)
  endif()
endforeach()

# --- install + exported package: find_package(lodgraph) -> lodgraph::lodgraph --------------------
install(TARGETS lodgraph_graph lodgraph_nodes lodgraph EXPORT lodgraphTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS lodgraph_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY graph/include/lodgraph DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY nodes/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lodgraph/nodes
  FILES_MATCHING PATTERN "*.hpp")
install(DIRECTORY schemas/ DESTINATION ${CMAKE_INSTALL_DATADIR}/lodgraph/schemas)
install(EXPORT lodgraphTargets NAMESPACE lodgraph:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lodgraph)
include(CMakePackageConfigHelpers)
configure_package_config_file(graph/cmake/lodgraphConfig.cmake.in
  ${CMAKE_BINARY_DIR}/lodgraphConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lodgraph)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/lodgraphConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/lodgraphConfig.cmake ${CMAKE_BINARY_DIR}/lodgraphConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lodgraph)

# --- fuzzing (issue 9): the targets ---------------------------------------------------------------
if(LODGRAPH_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
# --- end fuzzing ---------------------------------------------------------------------------------

# --- tests -------------------------------------------------------------------------------------
if(LODGRAPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
