

# Test data paths come from a generated header, not -D flags, so that every target keeps
# identical compile options and can reuse the one precompiled header.
configure_file(test_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/tests/test_config.h)

add_executable(stlgame_tests
  stl_parser_test.cc
  stl_robustness_test.cc
  csv_test.cc
  game_test.cc
  fictitious_play_test.cc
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

# A killed FSP run, resumed, reaches the same exploitability curve as an uninterrupted one.
add_test(NAME fsp_resume
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fsp_resume_test.sh $<TARGET_FILE:stlgame>
                 ${PROJECT_SOURCE_DIR}/configs/vehicles.yaml)
set_tests_properties(fsp_resume PROPERTIES TIMEOUT 600)
