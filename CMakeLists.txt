cmake_minimum_required(VERSION 3.18)
project(stlgame VERSION 0.1.0 LANGUAGES CXX)

# stlgame: Signal Temporal Logic games solved by fictitious self-play (L4DC 2025).
# Layers, each depending only on the ones before it (docs/architecture.md):
#   stlgame_core (stlgame/) -> stlgame_envs (envs/) -> stlgame_policies (policies/)
#   -> stlgame_trainers (trainers/) -> the `stlgame` executable (apps/).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(STLGAME_BUILD_TESTS "Build the GoogleTest suite" ON)
option(STLGAME_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)
option(STLGAME_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

# Everything comes from Debian packages (third_party/README.md); nothing is downloaded.
find_package(Torch REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

add_compile_options(-Wall -Wextra)
if(STLGAME_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# libtorch headers dominate compile time: one precompiled header, reused by every target.
# A PCH is only used when the compile flags match, so each PCH target links the packages
# whose interface flags (GFLAGS_IS_A_DLL, FMT_SHARED, GTEST_HAS_PTHREAD) its users see.
set(STLGAME_DEPS ${TORCH_LIBRARIES} fmt::fmt nlohmann_json::nlohmann_json yaml-cpp Eigen3::Eigen)
add_library(stlgame_pch OBJECT third_party/pch.cc)
target_link_libraries(stlgame_pch PUBLIC ${STLGAME_DEPS})
target_precompile_headers(stlgame_pch PRIVATE <torch/torch.h>)
add_library(stlgame_test_pch OBJECT third_party/pch.cc)
target_link_libraries(stlgame_test_pch PUBLIC ${STLGAME_DEPS} GTest::gtest)
target_precompile_headers(stlgame_test_pch PRIVATE <torch/torch.h>)

# stlgame_use_pch(target [test]): reuse the matching precompiled header.
function(stlgame_use_pch target)
  if(ARGC GREATER 1)
    target_precompile_headers(${target} REUSE_FROM stlgame_test_pch)
  else()
    target_precompile_headers(${target} REUSE_FROM stlgame_pch)
  endif()
endfunction()

add_library(stlgame_core
  stlgame/stl/formula.cc
  stlgame/stl/parser.cc
  stlgame/stl/robustness.cc
  stlgame/stl/temporal_kernels.cc
  stlgame/io/csv.cc
  stlgame/io/files.cc
  stlgame/io/yaml_config.cc
  stlgame/threads.cc
)

add_library(stlgame_envs
  envs/games.cc
  envs/scenario.cc
)
target_link_libraries(stlgame_envs PUBLIC stlgame_core)
stlgame_use_pch(stlgame_envs)

add_library(stlgame_policies
  policies/lstm_policy.cc
  policies/torchscript_policy.cc
  policies/actor_wrappers.cc
  policies/lstm_cell_kernels.cc
)
# Torch-free loops: no PCH, and -fno-trapping-math so that the clamps inside them do not
# stop GCC from vectorising (policies/lstm_cell_kernels.cc).
set_source_files_properties(policies/lstm_cell_kernels.cc PROPERTIES
  COMPILE_OPTIONS "-fno-trapping-math" SKIP_PRECOMPILE_HEADERS ON)
target_link_libraries(stlgame_policies PUBLIC stlgame_envs)
stlgame_use_pch(stlgame_policies)

add_library(stlgame_trainers
  trainers/rollout.cc
  trainers/fictitious_play.cc
  trainers/matrix_game.cc
  trainers/gradient_best_response.cc
  trainers/stl_fsp.cc
  trainers/profile_refinement.cc
  trainers/ppo_best_response.cc
)
target_link_libraries(stlgame_trainers PUBLIC stlgame_policies)
stlgame_use_pch(stlgame_trainers)
# The STL kernels split rows with at::parallel_for, an inline template that forks only in
# translation units compiled with OpenMP (docs/benchmarks.md, "Threads"). The PCH is built
# without -fopenmp, so this one file does not use it.
find_package(OpenMP REQUIRED)
set_source_files_properties(stlgame/stl/temporal_kernels.cc PROPERTIES
  COMPILE_OPTIONS "${OpenMP_CXX_FLAGS}" SKIP_PRECOMPILE_HEADERS ON)
# Link libgomp only: the imported target would add -fopenmp to every dependent file.
target_link_libraries(stlgame_core PUBLIC ${OpenMP_CXX_LIBRARIES})
target_include_directories(stlgame_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stlgame_core PUBLIC ${STLGAME_DEPS})
stlgame_use_pch(stlgame_core)

# The commit a binary was built from, for the run folders it writes (cmake/build_info.cmake).
set(STLGAME_BUILD_INFO ${CMAKE_CURRENT_BINARY_DIR}/build_info.cc)
add_custom_target(stlgame_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR} -DOUT=${STLGAME_BUILD_INFO}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${STLGAME_BUILD_INFO}
  COMMENT "build_info.cc: git describe")
add_executable(stlgame apps/stlgame_main.cc apps/cmd_stl.cc apps/cmd_fsp.cc apps/cmd_analysis.cc
  apps/fsp_config.cc apps/run_folder.cc apps/cmd_export.cc apps/cmd_eval.cc ${STLGAME_BUILD_INFO})
add_dependencies(stlgame stlgame_build_info)
set_source_files_properties(${STLGAME_BUILD_INFO} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
target_link_libraries(stlgame PRIVATE stlgame_trainers CLI11::CLI11)
target_compile_definitions(stlgame PRIVATE STLGAME_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
stlgame_use_pch(stlgame)

if(STLGAME_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(STLGAME_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
# libFuzzer targets (clang only, a build folder of their own): tests/fuzz/CMakeLists.txt.
option(STLGAME_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang++)" OFF)
if(STLGAME_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
