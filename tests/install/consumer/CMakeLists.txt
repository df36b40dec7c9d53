# A downstream project (e.g. a DCC plugin) linking an installed lodgraph through its CMake package.
cmake_minimum_required(VERSION 3.20)
project(lodgraph_consumer CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(lodgraph REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE lodgraph::lodgraph)
