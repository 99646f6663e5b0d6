# shelly_executor: the arm back-end interface, the simulated Shelly (world robot, backlash,
# seeded perturbation) and trajectory execution. No command-line code here.
add_library(shelly_executor lib/arm_backend.cpp lib/simulated_shelly.cpp lib/perturb.cpp
                            lib/execute.cpp)
target_include_directories(shelly_executor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(shelly_executor PUBLIC shelly_ik shelly_collision shelly_planning)
shelly_warnings(shelly_executor)

# The `shelly` command line (the only place that reads command lines and prints): one file per
# command family over cli_common (options with CLI11, JSON with nlohmann-json).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
add_subdirectory(viewer)
add_executable(shelly src/main.cpp src/cli_common.cpp src/cmd_ik.cpp src/cmd_collision.cpp
                      src/cmd_perception.cpp src/cmd_bench.cpp src/cmd_view.cpp
                      src/cmd_executor.cpp src/cmd_planning.cpp src/cmd_study.cpp)
target_link_libraries(shelly PRIVATE shelly_ik shelly_ik_bench shelly_collision shelly_collision_bench
                                     shelly_perception shelly_perception_bench shelly_viewer
                                     shelly_executor shelly_planning shelly_planning_bench
                                     shelly_planning_plot CLI11::CLI11
                                     nlohmann_json::nlohmann_json console_bridge::console_bridge
                                     opencv_core opencv_imgcodecs)
target_include_directories(shelly SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
shelly_warnings(shelly)
