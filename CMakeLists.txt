cmake_minimum_required(VERSION 3.22)
project(shelly LANGUAGES CXX VERSION 0.1.0)

# The Shelly manipulation stack. One library per module (shelly_<module>); see README.md.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SHELLY_WERROR "Treat warnings in the project's own code as errors" ON)
option(SHELLY_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SHELLY_TSAN "Build with ThreadSanitizer" OFF)
option(SHELLY_BUILD_TESTS "Build the test suite" ON)

if(SHELLY_SANITIZE AND SHELLY_TSAN)
  message(FATAL_ERROR "SHELLY_SANITIZE (ASan+UBSan) and SHELLY_TSAN cannot be combined")
endif()
if(SHELLY_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)  # as for ASan below
endif()

if(SHELLY_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen switches to its own aligned malloc under ASan (__SANITIZE_ADDRESS__), which breaks
  # the ABI with Debian's uninstrumented Eigen users (KDL frees our vectors and we free its):
  # glibc's x86-64 malloc is 16-byte aligned, so keep the plain allocator as they do.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

# Warnings for the project's own targets only (third-party headers are SYSTEM).
function(shelly_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow=local)
  if(SHELLY_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# The robot description shipped with the project.
set(SHELLY_URDF "${CMAKE_CURRENT_SOURCE_DIR}/meshes/shelly/shelly.urdf")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_path(TINYXML_INCLUDE_DIR tinyxml.h REQUIRED)
find_library(TINYXML_LIBRARY tinyxml REQUIRED)

add_subdirectory(common)
add_subdirectory(ik)
add_subdirectory(collision)
add_subdirectory(perception)
add_subdirectory(planning)
add_subdirectory(executor)

if(SHELLY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Installing: `cmake --install build --prefix P` puts the binary in P/bin and the robot files
# (URDF, ACM, meshes) in P/share/shelly, where the binary looks for them (../share/shelly
# from its own location; see executor/src/cli_common.h, ResolveUrdf). Run from the build tree,
# build/executor/shelly finds the source tree's meshes/shelly the same way (../../meshes).
install(TARGETS shelly RUNTIME DESTINATION bin)
install(FILES meshes/shelly/shelly.urdf meshes/shelly/shelly.acm DESTINATION share/shelly)
install(DIRECTORY meshes/shelly/stl DESTINATION share/shelly)
