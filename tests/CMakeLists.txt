find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test helpers (KDL as the independent reference implementation).
add_library(shelly_test_support INTERFACE)
target_include_directories(shelly_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(shelly_test_support INTERFACE shelly_kdl_reference GTest::gtest GTest::gtest_main)
target_compile_definitions(shelly_test_support INTERFACE SHELLY_URDF="${SHELLY_URDF}")

# shelly_add_test(NAME SOURCES... LIBS ...): one gtest executable, its tests registered in ctest.
function(shelly_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE shelly_test_support ${ARG_LIBS})
  shelly_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

find_package(Threads REQUIRED)
add_subdirectory(ik)
add_subdirectory(collision)
add_subdirectory(perception)
add_subdirectory(executor)
