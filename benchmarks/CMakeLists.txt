

add_executable(stl_benchmark stl_benchmark.cc)
target_link_libraries(stl_benchmark PRIVATE stlgame_core benchmark::benchmark)
stlgame_use_pch(stl_benchmark)

# Reads configs/ through tests/test_config.h (STLGAME_SOURCE_DIR).
add_executable(fsp_benchmark fsp_benchmark.cc)
target_include_directories(fsp_benchmark PRIVATE ${PROJECT_BINARY_DIR}/tests/generated)
target_link_libraries(fsp_benchmark PRIVATE stlgame_trainers benchmark::benchmark)
stlgame_use_pch(fsp_benchmark)

# The zero-sum LP of the 'nash' rule: solve times and the near-duplicate stress games.
add_executable(matrix_game_benchmark matrix_game_benchmark.cc)
target_link_libraries(matrix_game_benchmark PRIVATE stlgame_trainers)
