# The command line: exit codes and error messages for bad input.
add_test(NAME executor.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:shelly>)
set_tests_properties(executor.cli PROPERTIES LABELS cli)
