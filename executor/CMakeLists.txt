# shelly_executor: the arm back-end interface, the simulated Shelly (world robot, backlash,
# seeded perturbation), the simulated world (scene, head camera) and trajectory execution.
# No command-line code here.
add_library(shelly_executor lib/arm_backend.cpp lib/simulated_shelly.cpp lib/perturb.cpp
                            lib/execute.cpp lib/sim_world.cpp lib/visual_servo.cpp
                            lib/grasp_candidates.cpp lib/compute_clock.cpp)
target_sources(shelly_executor PRIVATE lib/collision_audit.cpp)
# Kinematic self-calibration from the hand's tags (calibration.h).
target_sources(shelly_executor PRIVATE lib/calibration.cpp lib/self_calibration.cpp)
target_include_directories(shelly_executor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(shelly_executor PUBLIC shelly_ik shelly_collision shelly_planning shelly_perception)
shelly_warnings(shelly_executor)
# The grasp-a-cup task files and the task runner (task_file.h, grasp_task.h).
target_sources(shelly_executor PRIVATE lib/task_file.cpp)
target_link_libraries(shelly_executor PRIVATE shelly_common)

# `shelly bench grasp`: randomized grasp tasks, their aggregation, goals and JSON.
add_library(shelly_executor_bench bench/grasp_bench.cpp bench/grasp_bench_report.cpp
                                  bench/grasp_bench_audit.cpp bench/grasp_bench_runner.cpp
                                  bench/grasp_bench_refusal.cpp)
target_include_directories(shelly_executor_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(shelly_executor_bench PUBLIC shelly_executor shelly_bench_goals
                                            PRIVATE shelly_perception_bench shelly_collision_bench)
shelly_warnings(shelly_executor_bench)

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
                                     shelly_executor shelly_executor_bench shelly_planning shelly_planning_bench
                                     shelly_planning_plot CLI11::CLI11
                                     nlohmann_json::nlohmann_json console_bridge::console_bridge
                                     opencv_core opencv_imgcodecs)
target_include_directories(shelly SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
shelly_warnings(shelly)

# The task runner (grasp_task.h) on the simulated world, and `shelly run` (cmd_run.cpp).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
target_sources(shelly_executor PRIVATE lib/grasp_task.cpp)
target_include_directories(shelly_executor SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(shelly_executor PRIVATE shelly_planning_plot ${OCTOMAP_LIBRARIES}
                                              opencv_core opencv_imgproc opencv_imgcodecs)
target_sources(shelly PRIVATE src/cmd_run.cpp)
target_sources(shelly PRIVATE src/run_replay.cpp src/run_replay_cli.cpp)  # shelly run --html: the run record as a replay
