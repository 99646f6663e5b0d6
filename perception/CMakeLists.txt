# shelly_perception: RGB-D input, the software renderer (simulated camera and self-filter),
# depth noise, self-filter, OctoMap, table/cup, AprilTags. OpenCV and apriltag live here only.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d video)
find_library(APRILTAG_LIBRARY apriltag REQUIRED)
find_library(APRILTAG_UTILS_LIBRARY apriltag-utils REQUIRED)  # image_u8 and friends
find_path(APRILTAG_INCLUDE_DIR apriltag/apriltag.h REQUIRED)

add_library(shelly_perception
  src/camera.cpp
  src/renderer.cpp
  src/simulated_camera.cpp
  src/fiducials.cpp
  src/mesh_padding.cpp
  src/self_filter.cpp
  src/occupancy_map.cpp
  src/tabletop.cpp
  src/table_outline.cpp
  src/mug.cpp)
target_include_directories(shelly_perception PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(shelly_perception SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_include_directories(shelly_perception SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS} ${APRILTAG_INCLUDE_DIR})
target_link_libraries(shelly_perception PUBLIC shelly_collision shelly_ik opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_video
  PRIVATE ${OCTOMAP_LIBRARIES} ${APRILTAG_LIBRARY} ${APRILTAG_UTILS_LIBRARY})
shelly_warnings(shelly_perception)

# Simulated frames and the perception benchmark (tests use the simulator too).
add_library(shelly_perception_bench bench/tabletop_sim.cpp bench/perception_benchmark.cpp bench/perception_benchmark_report.cpp)
target_include_directories(shelly_perception_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(shelly_perception_bench PUBLIC shelly_perception shelly_bench_goals PRIVATE shelly_collision_bench)
# libapriltag alone is timed beside the TagDetector (apriltag_only_ms).
target_include_directories(shelly_perception_bench SYSTEM PRIVATE ${APRILTAG_INCLUDE_DIR})
target_link_libraries(shelly_perception_bench PRIVATE ${APRILTAG_LIBRARY} ${APRILTAG_UTILS_LIBRARY})
shelly_warnings(shelly_perception_bench)

# Google Benchmark of the renderer (not a test: speed goals live in benchmarks).
find_package(benchmark REQUIRED)
add_executable(render_benchmark bench/render_benchmark.cpp)
target_link_libraries(render_benchmark PRIVATE shelly_perception_bench benchmark::benchmark)
target_compile_definitions(render_benchmark PRIVATE SHELLY_URDF="${SHELLY_URDF}")
shelly_warnings(render_benchmark)
