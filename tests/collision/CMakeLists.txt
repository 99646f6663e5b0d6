shelly_add_test(collision_checker_test SOURCES collision_checker_test.cpp LIBS shelly_collision shelly_collision_bench shelly_ik)
target_include_directories(collision_checker_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(collision_checker_test PRIVATE ${OCTOMAP_LIBRARIES} Threads::Threads)
shelly_add_test(geometry_test SOURCES geometry_test.cpp LIBS shelly_collision shelly_collision_bench fcl)
target_compile_definitions(geometry_test PRIVATE SHELLY_MESH_DIR="${CMAKE_SOURCE_DIR}/meshes/shelly/stl")
shelly_add_test(allowed_collision_matrix_test SOURCES allowed_collision_matrix_test.cpp LIBS shelly_collision)
shelly_add_test(world_test SOURCES world_test.cpp LIBS shelly_collision)
# Replaces global operator new to count allocations: its own executable.
shelly_add_test(collision_no_allocation_test SOURCES no_allocation_test.cpp LIBS shelly_collision shelly_collision_bench)
shelly_add_test(sphere_precheck_test SOURCES sphere_precheck_test.cpp LIBS shelly_collision shelly_collision_bench shelly_ik fcl)
target_include_directories(sphere_precheck_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(sphere_precheck_test PRIVATE ${OCTOMAP_LIBRARIES})
# The right hand against its own meshes: grasp frame, tag plate, fingers, elbow (issue 10).
shelly_add_test(hand_test SOURCES hand_test.cpp LIBS shelly_collision shelly_ik)
# The apart-proofs of robot pairs (CollisionChecker::ApartProofs), checked cell by cell by FCL.
shelly_add_test(apart_proof_test SOURCES apart_proof_test.cpp LIBS shelly_collision shelly_ik fcl)
# The apart-proof cache: shared by shape content across loads of the model, never for another mesh.
shelly_add_test(apart_proof_cache_test SOURCES apart_proof_cache_test.cpp LIBS shelly_collision shelly_collision_bench shelly_ik)
target_link_libraries(apart_proof_cache_test PRIVATE Threads::Threads)
# The pre-check's shortcuts past the spheres, each against the path it replaces.
shelly_add_test(precheck_shortcuts_test SOURCES precheck_shortcuts_test.cpp LIBS shelly_collision shelly_collision_bench shelly_ik)
# The pre-check's hull bound of a link mesh against fixed primitives, against FCL and the dense walk.
shelly_add_test(hull_bound_test SOURCES hull_bound_test.cpp LIBS shelly_collision shelly_collision_bench shelly_ik fcl)
