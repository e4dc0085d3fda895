

# Test data paths come from a generated header, not -D flags, so that every target keeps
# identical compile options and can reuse the one precompiled header.
configure_file(test_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/tests/test_config.h)

add_executable(stlgame_tests
  stl_parser_test.cc
  stl_robustness_test.cc
  csv_test.cc
  game_test.cc
  fictitious_play_test.cc
  hardening_test.cc
  torchscript_test.cc
  ppo_test.cc
)
target_include_directories(stlgame_tests PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(stlgame_tests PRIVATE stlgame_trainers GTest::gtest GTest::gtest_main)
stlgame_use_pch(stlgame_tests test)

include(GoogleTest)
gtest_discover_tests(stlgame_tests DISCOVERY_TIMEOUT 60)

# The command-line contract: exit codes and one-line errors.
add_test(NAME cli_errors
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors_test.sh $<TARGET_FILE:stlgame>
                 ${CMAKE_CURRENT_SOURCE_DIR}/data)

# `stlgame meta-game` writes the restricted game the run solved (its Nash value is the
# logged U(avg, avg)).
add_test(NAME meta_game
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/meta_game_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml)

# `stlgame refine` and `exploit --refined`: the refined folder and its union game.
add_test(NAME refine
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/refine_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml)

# A killed FSP run, resumed, reaches the same exploitability curve as an uninterrupted one.
add_test(NAME fsp_resume
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fsp_resume_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml)
set_tests_properties(fsp_resume PROPERTIES TIMEOUT 600)
# The same under the restricted-Nash averaging rule, whose averages of an earlier iteration
# (exploit --iteration) are read from the log in state.json (RunFolder::average_weights),
# with two members per BR (--keep-restarts 2): the populations grow by two per iteration and
# the cached restricted game is rebuilt on resume in the steps it grew by.
add_test(NAME fsp_resume_nash
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fsp_resume_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml --averaging nash --keep-restarts 2)
set_tests_properties(fsp_resume_nash PROPERTIES TIMEOUT 600)
# And with stochastic members (--action-noise): the noise bank comes from the seed and each
# BR's training noise from its own derived seed, so a resumed run redraws both exactly.
add_test(NAME fsp_resume_action_noise
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fsp_resume_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml --averaging nash --keep-restarts 2
                 --action-noise 0.3 --noise-samples 2)
set_tests_properties(fsp_resume_action_noise PROPERTIES TIMEOUT 600)
# And under the robust rule, whose robust members come after each iteration's BRs (three
# members a player per iteration with --keep-restarts 2), the averages pure on them.
add_test(NAME fsp_resume_robust
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fsp_resume_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml --averaging robust --keep-restarts 2)
set_tests_properties(fsp_resume_robust PROPERTIES TIMEOUT 600)

# --- Hardening (docs/reliability.md) ------------------------------------------------------
# The committed fuzz corpora (crash inputs included) replayed through the fuzz targets'
# checks without libFuzzer, in every build (the sanitizer build too).
add_executable(fuzz_replay fuzz/replay_main.cc fuzz/fuzz_spec.cc fuzz/fuzz_csv.cc
                           fuzz/fuzz_config.cc fuzz/fuzz_scenario.cc
                           ${PROJECT_SOURCE_DIR}/apps/fsp_config.cc)
target_link_libraries(fuzz_replay PRIVATE stlgame_trainers)
stlgame_use_pch(fuzz_replay)
foreach(target spec csv config scenario)
  add_test(NAME fuzz_replay_${target}
           COMMAND fuzz_replay fuzz_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_${target})
endforeach()

# Every file of tests/bad_inputs/ through the command that reads it: exit 2, one error
# line, the output folder unchanged. Split by command so that ctest -j runs them side by side.
add_test(NAME bad_inputs_stl
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR} stl-spec stl-trace)
add_test(NAME bad_inputs_scenario
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR} fsp-scenario)
add_test(NAME bad_inputs_run
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR} run-config run-state run-policy eval-policy)
set_tests_properties(bad_inputs_stl bad_inputs_scenario bad_inputs_run PROPERTIES TIMEOUT 600)

# A run folder that cannot be written (full tmpfs, file-size limit, a file in place of the
# folder) gives a clear error and keeps the last good checkpoint; extreme but valid
# settings end in the NaN guard's clean stop.
add_test(NAME run_folder_faults
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_folder_faults_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(run_folder_faults PROPERTIES TIMEOUT 600)

# Every tracked C++ file is as clang-format (.clang-format) writes it.
add_test(NAME format COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/format_test.sh ${PROJECT_SOURCE_DIR})

# scripts/ and benchmarks/: --help on every script, bad arguments refused before any
# output is written.
add_test(NAME scripts_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts_cli_test.sh ${PROJECT_SOURCE_DIR})

# TorchScript export read by Debian's python3-torch: an exported mixture, stepped in
# Python over the observations of a C++ evaluation episode, gives the same actions.
add_test(NAME torchscript_python
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/torchscript_python_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(torchscript_python PROPERTIES TIMEOUT 300)
