# libFuzzer targets (docs/reliability.md). Only with -DSTLGAME_FUZZ=ON and clang++, in a
# build folder of their own; build only these targets:
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DSTLGAME_FUZZ=ON \
#         -DSTLGAME_BUILD_TESTS=OFF -DSTLGAME_BUILD_BENCHMARKS=OFF
#   cmake --build build-fuzz -j1 --target fuzz_spec fuzz_csv fuzz_config fuzz_scenario
# Each target compiles the sources it fuzzes itself, with coverage and sanitizers, so the
# normal libraries (and their precompiled header) are not built. Only fuzz_scenario links
# libtorch (the games build tensors); the other three are torch-free.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "STLGAME_FUZZ needs clang++ (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

set(STLGAME_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                       -fno-omit-frame-pointer -g)
set(src ${PROJECT_SOURCE_DIR})

function(stlgame_fuzz_target name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${src})
  target_compile_options(${name} PRIVATE ${STLGAME_FUZZ_FLAGS})
  target_compile_definitions(${name} PRIVATE STLGAME_LIBFUZZER)
  target_link_options(${name} PRIVATE ${STLGAME_FUZZ_FLAGS})
endfunction()

stlgame_fuzz_target(fuzz_spec fuzz_spec.cc ${src}/stlgame/stl/parser.cc ${src}/stlgame/stl/formula.cc)
stlgame_fuzz_target(fuzz_csv fuzz_csv.cc ${src}/stlgame/io/csv.cc ${src}/stlgame/io/files.cc)
stlgame_fuzz_target(fuzz_config fuzz_config.cc ${src}/apps/fsp_config.cc
                    ${src}/stlgame/io/yaml_config.cc ${src}/trainers/fictitious_play.cc
                    ${src}/trainers/matrix_game.cc
                    ${src}/stlgame/stl/formula.cc ${src}/stlgame/stl/parser.cc)
target_link_libraries(fuzz_config PRIVATE yaml-cpp Eigen3::Eigen)
stlgame_fuzz_target(fuzz_scenario fuzz_scenario.cc ${src}/envs/scenario.cc ${src}/envs/games.cc
                    ${src}/stlgame/io/yaml_config.cc ${src}/stlgame/io/csv.cc
                    ${src}/stlgame/io/files.cc ${src}/stlgame/stl/parser.cc ${src}/stlgame/stl/formula.cc
                    ${src}/stlgame/stl/robustness.cc ${src}/stlgame/stl/temporal_kernels.cc)
target_link_libraries(fuzz_scenario PRIVATE ${TORCH_LIBRARIES} yaml-cpp Eigen3::Eigen fmt::fmt)
