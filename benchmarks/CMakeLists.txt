

add_executable(stl_benchmark stl_benchmark.cc)
target_link_libraries(stl_benchmark PRIVATE stlgame_core benchmark::benchmark)
stlgame_use_pch(stl_benchmark)
