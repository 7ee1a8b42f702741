# End-to-end tests of the `inkcell` command-line tool: real processes, real files in a temp dir.
if(INKCELL_BUILD_TESTS)
  inkcell_test(NAME cli_test SOURCES cli_test.cc LIBS inkcell_sim inkcell_common)
  target_compile_definitions(cli_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>")
  add_dependencies(cli_test inkcell)
endif()
