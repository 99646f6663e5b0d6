find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
shelly_add_test(viewer_test SOURCES viewer_test.cpp LIBS shelly_viewer shelly_collision nlohmann_json::nlohmann_json)
target_include_directories(viewer_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(viewer_test PRIVATE ${OCTOMAP_LIBRARIES})
# Runs Debian's chromium headless (each test a few browser runs).
shelly_add_test(viewer_browser_test SOURCES browser_test.cpp LIBS shelly_viewer shelly_collision nlohmann_json::nlohmann_json
                opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(viewer_browser_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(viewer_browser_test PRIVATE ${OCTOMAP_LIBRARIES})
# `shelly view` on the command line (exit codes, messages naming file:line:column).
add_test(NAME viewer.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/view_cli_test.sh $<TARGET_FILE:shelly>)
set_tests_properties(viewer.cli PROPERTIES LABELS viewer)
# `shelly run --html`'s converter (a CLI source compiled in: the task's scene, the record).
shelly_add_test(run_replay_test SOURCES run_replay_test.cpp ${PROJECT_SOURCE_DIR}/executor/src/run_replay.cpp
                LIBS shelly_viewer shelly_executor shelly_collision_bench shelly_perception_bench nlohmann_json::nlohmann_json)
target_include_directories(run_replay_test PRIVATE ${PROJECT_SOURCE_DIR}/executor/src)
