# libFuzzer targets (issue 9). Built only with -DLODGRAPH_FUZZ=ON and clang (top-level CMakeLists.txt,
# fuzzing block); usage in tests/fuzz/README.md.
#
# To keep the fuzz build small, only the code under test is instrumented and each target compiles
# just the node sources it needs: lodgraph_graph (engine, graph parser, cache, value types) is
# instrumented; fuzz_obj / fuzz_ply / fuzz_cache_entry add their readers and deserializers. Only
# fuzz_graph needs the whole node registry (real validation; only the static node tables run):
#   LODGRAPH_FUZZ_NODES_LIB=<normal build>/liblodgraph_nodes.so  links that library (the gcc build
#     CI makes anyway; same checkout, same headers). Its liblodgraph_graph.so.0 dependency binds
#     by soname to the instrumented one of this build, so the graph code under test is instrumented.
#   empty: lodgraph_nodes is built here, unoptimized and uninstrumented (-O0 -g0; slow to build).
set(LODGRAPH_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer -O1 -g)
target_compile_options(lodgraph_graph PRIVATE ${LODGRAPH_FUZZ_FLAGS})
target_link_options(lodgraph_graph PRIVATE -fsanitize=address,undefined)
target_compile_options(lodgraph_nodes PRIVATE -O0 -g0)
set(_nodes ${PROJECT_SOURCE_DIR}/nodes)

function(lodgraph_fuzz_target name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${_nodes})
  target_compile_options(${name} PRIVATE ${LODGRAPH_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE lodgraph_graph)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endfunction()

set(LODGRAPH_FUZZ_NODES_LIB "" CACHE FILEPATH
  "liblodgraph_nodes.so of a normal build, for fuzz_graph (empty: build lodgraph_nodes here)")
lodgraph_fuzz_target(fuzz_graph)
if(LODGRAPH_FUZZ_NODES_LIB)
  target_link_libraries(fuzz_graph PRIVATE ${LODGRAPH_FUZZ_NODES_LIB})
else()
  target_link_libraries(fuzz_graph PRIVATE lodgraph_nodes)
endif()
lodgraph_fuzz_target(fuzz_obj ${_nodes}/io/obj_reader.cpp ${_nodes}/io/mesh_soup.cpp)
lodgraph_fuzz_target(fuzz_ply ${_nodes}/common/ply.cpp ${_nodes}/io/mesh_soup.cpp)
lodgraph_fuzz_target(fuzz_cache_entry ${_nodes}/simplify/edge_collapse.cpp ${_nodes}/voxel/voxel_hits.cpp
  ${_nodes}/render/render_core.cpp ${_nodes}/common/alpha_maps.cpp)
target_link_libraries(fuzz_cache_entry PRIVATE embree OpenImageIO::OpenImageIO)

set(LODGRAPH_FUZZ_TARGETS fuzz_graph fuzz_obj fuzz_ply fuzz_cache_entry)
add_custom_target(fuzz_all DEPENDS ${LODGRAPH_FUZZ_TARGETS})
