# shelly_common: small header-only helpers shared by the readers of the project's text files
# (the planning problem set, the viewer's trajectory CSV, the grasp task files).
add_library(shelly_common INTERFACE)
target_include_directories(shelly_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
