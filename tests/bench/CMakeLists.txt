# Google Benchmark harness. `cmake --build build --target bench` builds and runs every benchmark
# (tests/bench/bench_*.cpp) and prints one table. meshoptimizer is a benchmark-only dependency.
find_package(benchmark REQUIRED)
find_package(meshoptimizer CONFIG QUIET)
file(GLOB LODGRAPH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
if(LODGRAPH_BENCH_SOURCES)
  add_executable(lodgraph_bench ${LODGRAPH_BENCH_SOURCES})
  target_link_libraries(lodgraph_bench PRIVATE lodgraph_allocator lodgraph lodgraph_testsupport benchmark::benchmark
    benchmark::benchmark_main embree OpenImageIO::OpenImageIO PkgConfig::OCIO)
  if(TARGET meshoptimizer::meshoptimizer)
    target_link_libraries(lodgraph_bench PRIVATE meshoptimizer::meshoptimizer)
    target_compile_definitions(lodgraph_bench PRIVATE LODGRAPH_HAVE_MESHOPTIMIZER=1)
  endif()
  target_include_directories(lodgraph_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # One all-macro Simplify, for instruction counts under callgrind (callgrind_simplify.sh).
  add_executable(lodgraph_simplify_once simplify_once.cpp)
  target_link_libraries(lodgraph_simplify_once PRIVATE lodgraph_allocator lodgraph)
  add_custom_target(bench
    COMMAND lodgraph_bench --benchmark_counters_tabular=true $ENV{LODGRAPH_BENCH_ARGS}
    DEPENDS lodgraph_bench WORKING_DIRECTORY ${CMAKE_BINARY_DIR} USES_TERMINAL)
endif()
