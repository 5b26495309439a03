# A separate project that uses an installed hgg through find_package (the install_and_consume
# test builds it; see the top-level CMakeLists.txt).
cmake_minimum_required(VERSION 3.25)
project(hgg_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(hgg 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE hgg::hgg)
