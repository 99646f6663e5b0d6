# The command line: exit codes, messages and JSON for good and hostile input (cli_test.sh, in
# four sections that ctest can run side by side).
foreach(section ik robot perception bench)
  add_test(NAME executor.cli.${section}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:shelly> ${section})
  set_tests_properties(executor.cli.${section} PROPERTIES LABELS cli)
endforeach()
