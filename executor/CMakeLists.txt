# The `shelly` command line (the only place that reads command lines and prints).
add_executable(shelly src/main.cpp)
target_link_libraries(shelly PRIVATE shelly_ik shelly_ik_bench shelly_collision shelly_collision_bench shelly_perception shelly_perception_bench)
target_compile_definitions(shelly PRIVATE SHELLY_DEFAULT_URDF="${SHELLY_URDF}")
shelly_warnings(shelly)
