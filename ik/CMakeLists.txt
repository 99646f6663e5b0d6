# shelly_ik: robot model (URDF), kinematics, LM-IK. Needs only Eigen and the URDF parser.
add_library(shelly_ik
  src/robot_model.cpp
  src/kinematic_chain.cpp
  src/lm_ik.cpp)
target_include_directories(shelly_ik PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(shelly_ik SYSTEM PRIVATE ${urdfdom_INCLUDE_DIRS} ${TINYXML_INCLUDE_DIR})
target_link_libraries(shelly_ik PUBLIC Eigen3::Eigen PRIVATE ${urdfdom_LIBRARIES} ${TINYXML_LIBRARY})
target_compile_definitions(shelly_ik PRIVATE TIXML_USE_STL)
shelly_warnings(shelly_ik)

# shelly_ik_bench: the TRAC-IK protocol, with KDL's solvers as peers (KDL belongs here, not in
# shelly_ik).
find_package(orocos_kdl REQUIRED)
find_library(KDL_PARSER_LIBRARY kdl_parser REQUIRED)
find_path(KDL_PARSER_INCLUDE_DIR kdl_parser/kdl_parser.hpp REQUIRED)
add_library(shelly_kdl_reference INTERFACE)
target_include_directories(shelly_kdl_reference SYSTEM INTERFACE ${orocos_kdl_INCLUDE_DIRS} ${KDL_PARSER_INCLUDE_DIR})
target_link_libraries(shelly_kdl_reference INTERFACE ${orocos_kdl_LIBRARIES} ${KDL_PARSER_LIBRARY} ${urdfdom_LIBRARIES})

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# shelly_bench_goals: how every benchmark states and prints its goals (nlohmann-json only).
find_package(nlohmann_json REQUIRED)
add_library(shelly_bench_goals bench/goals/bench_goals.cpp)
target_include_directories(shelly_bench_goals PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench/goals)
target_link_libraries(shelly_bench_goals PUBLIC nlohmann_json::nlohmann_json)
shelly_warnings(shelly_bench_goals)

add_library(shelly_ik_bench bench/ik_benchmark.cpp bench/ik_benchmark_plot.cpp bench/ik_benchmark_report.cpp)
target_include_directories(shelly_ik_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_include_directories(shelly_ik_bench SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(shelly_ik_bench PUBLIC shelly_ik shelly_bench_goals PRIVATE shelly_kdl_reference opencv_core opencv_imgproc opencv_imgcodecs)
shelly_warnings(shelly_ik_bench)
