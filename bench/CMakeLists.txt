find_package(benchmark REQUIRED)
add_executable(bench_winner bench_winner.cpp)
target_link_libraries(bench_winner PRIVATE hgg benchmark::benchmark)
