find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test helpers (KDL as the independent reference implementation).
add_library(shelly_test_support INTERFACE)
target_include_directories(shelly_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(shelly_test_support INTERFACE shelly_kdl_reference GTest::gtest GTest::gtest_main)
# Every test process gets a temporary folder of its own (support/unique_temp_dir.cpp).
target_sources(shelly_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support/unique_temp_dir.cpp)
target_compile_definitions(shelly_test_support INTERFACE SHELLY_URDF="${SHELLY_URDF}")

# shelly_add_test(NAME SOURCES... LIBS ... [LABEL L]): one gtest executable, its tests
# registered in ctest with the label L (default: the module folder's name, so `ctest -L ik`).
# Parameterised tests are named by their name generators (no "GetParam() = <bytes>" dumps).
function(shelly_add_test name)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_LABEL)
    get_filename_component(ARG_LABEL ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE shelly_test_support ${ARG_LIBS})
  shelly_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES PROPERTIES LABELS ${ARG_LABEL})
endfunction()

find_package(Threads REQUIRED)

# The allocation counter the no-allocation tests rely on, checked on its own.
shelly_add_test(count_allocations_test SOURCES support/count_allocations_test.cpp LABEL support)
target_link_libraries(count_allocations_test PRIVATE Eigen3::Eigen)
add_subdirectory(ik)
add_subdirectory(collision)
add_subdirectory(perception)
add_subdirectory(planning)
add_subdirectory(executor)
add_subdirectory(viewer)

# The text readers' shared control-byte scan (shelly/common/control_byte.h).
shelly_add_test(control_byte_test SOURCES support/control_byte_test.cpp LIBS shelly_common LABEL support)
