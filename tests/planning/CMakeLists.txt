shelly_add_test(planner_test SOURCES planner_test.cpp
                LIBS shelly_planning shelly_planning_bench shelly_collision shelly_ik)
shelly_add_test(planning_problems_test SOURCES planning_problems_test.cpp LIBS shelly_planning_bench)
# Every byte prefix of the committed set, non-finite / huge / hex numbers in every field, binary bytes.
shelly_add_test(planning_problems_prefix_test SOURCES planning_problems_prefix_test.cpp LIBS shelly_planning_bench)
# Writes a benchmark log and feeds it to Debian's /usr/bin/ompl_benchmark_statistics (ompl-demos,
# installed by scripts/install-deps.sh): fails, never skips, if the script is missing.
shelly_add_test(planning_benchmark_log_test SOURCES planning_benchmark_log_test.cpp
                LIBS shelly_planning_bench)
shelly_add_test(time_parameterization_test SOURCES time_parameterization_test.cpp LIBS shelly_planning)
shelly_add_test(cartesian_test SOURCES cartesian_test.cpp LIBS shelly_planning)
# Replaces the global allocator to count allocations: its own executable.
shelly_add_test(planning_no_allocation_test SOURCES no_allocation_test.cpp LIBS shelly_planning)
