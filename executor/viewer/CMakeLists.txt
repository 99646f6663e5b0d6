# shelly_viewer: self-contained HTML replays (three.js from Debian's libjs-three inlined at
# write time). Knows the robot model and the world; no OpenCV, no OMPL.
find_package(fcl REQUIRED)
find_package(octomap REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_library(shelly_viewer src/viewer.cpp src/trajectory_csv.cpp src/page_template.cpp)
target_include_directories(shelly_viewer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(shelly_viewer SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(shelly_viewer PUBLIC shelly_ik shelly_collision
                                    PRIVATE fcl ${OCTOMAP_LIBRARIES} nlohmann_json::nlohmann_json shelly_common)
shelly_warnings(shelly_viewer)
