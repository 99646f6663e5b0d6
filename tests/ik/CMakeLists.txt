shelly_add_test(robot_model_test SOURCES robot_model_test.cpp LIBS shelly_ik)
shelly_add_test(kinematic_chain_test SOURCES kinematic_chain_test.cpp LIBS shelly_ik)
shelly_add_test(lm_ik_test SOURCES lm_ik_test.cpp LIBS shelly_ik)
target_link_libraries(lm_ik_test PRIVATE Threads::Threads)  # one solver per thread
# Status against an independent (KDL) recomputation over 108 000 seeded solves.
shelly_add_test(ik_status_property_test SOURCES ik_status_property_test.cpp LIBS shelly_ik)
# Replaces global operator new to count allocations: its own executable.
shelly_add_test(ik_no_allocation_test SOURCES no_allocation_test.cpp LIBS shelly_ik)

# Debian's check_urdf must accept the shipped description.
find_program(CHECK_URDF check_urdf REQUIRED)
add_test(NAME urdf.check_urdf_accepts_shelly COMMAND ${CHECK_URDF} ${SHELLY_URDF})
set_tests_properties(urdf.check_urdf_accepts_shelly PROPERTIES LABELS ik)
