# shelly_planning: OMPL joint-space planning over collision/ with IK goal regions and
# post-processing (planner.cpp), time-optimal parameterization of joint-space paths and
# Cartesian tool-axis moves (Eigen waypoints only). OMPL is used inside this module only
# (planning/include shows none of it).
find_package(ompl REQUIRED)

add_library(shelly_planning
  src/planner.cpp
  src/time_parameterization.cpp
  src/cartesian.cpp)
target_include_directories(shelly_planning PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(shelly_planning SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(shelly_planning PUBLIC shelly_collision shelly_ik PRIVATE ${OMPL_LIBRARIES})
shelly_warnings(shelly_planning)

# The problem set reader and `shelly bench planning` (tests use the problems too).
add_library(shelly_planning_bench bench/planning_problems.cpp bench/planning_benchmark.cpp)
target_include_directories(shelly_planning_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench
                                                 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(shelly_planning_bench SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(shelly_planning_bench PUBLIC shelly_planning shelly_collision_bench shelly_bench_goals
                                            PRIVATE ${OMPL_LIBRARIES} shelly_common)
target_compile_definitions(shelly_planning_bench PUBLIC
  SHELLY_PLANNING_PROBLEMS="${CMAKE_CURRENT_SOURCE_DIR}/bench/problems.txt")
shelly_warnings(shelly_planning_bench)

# The PNG of a path (perception's renderer).
add_library(shelly_planning_plot bench/planning_plot.cpp)
target_include_directories(shelly_planning_plot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(shelly_planning_plot PUBLIC shelly_planning_bench shelly_perception)
shelly_warnings(shelly_planning_plot)

install(FILES bench/problems.txt DESTINATION share/shelly RENAME planning_problems.txt)
