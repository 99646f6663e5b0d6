# The command line: exit codes, messages and JSON for good and hostile input (cli_test.sh, in
# five sections that ctest can run side by side).
foreach(section ik robot perception bench run)
  add_test(NAME executor.cli.${section}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:shelly> ${section})
  set_tests_properties(executor.cli.${section} PROPERTIES LABELS cli)
endforeach()

# Three `shelly bench collision` processes side by side: each exits 0/1 with its JSON and leaves
# no table mesh in TMPDIR (the per-process mesh file of 963d868).
add_test(NAME executor.cli.bench_side_by_side
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_side_by_side_test.sh $<TARGET_FILE:shelly> 3)
set_tests_properties(executor.cli.bench_side_by_side PROPERTIES LABELS cli)

# Where the binary finds its robot files: installed into a temporary prefix, and copied into a
# tree laid out like the source tree; both run from another folder.
foreach(mode install copy)
  add_test(NAME executor.relocation.${mode}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/relocation_test.sh ${mode} ${CMAKE_COMMAND}
                   ${CMAKE_BINARY_DIR} $<TARGET_FILE:shelly> ${CMAKE_SOURCE_DIR})
  set_tests_properties(executor.relocation.${mode} PROPERTIES LABELS cli)
endforeach()

# The benchmark reports (goals, text, JSON) on known figures.
shelly_add_test(bench_report_test SOURCES bench_report_test.cpp
                LIBS shelly_ik_bench shelly_collision_bench shelly_perception_bench
                     shelly_executor_bench shelly_planning_bench LABEL cli)

# The arm back-end, the simulated Shelly and trajectory execution (label executor).
shelly_add_test(executor_test SOURCES simulated_shelly_test.cpp execute_test.cpp
                LIBS shelly_executor LABEL executor)

# The task runner's compute accounting: process CPU less the simulator's (label executor).
shelly_add_test(compute_clock_test SOURCES compute_clock_test.cpp LIBS shelly_executor LABEL executor)

# The grasp-a-cup command files (label executor).
shelly_add_test(task_file_test SOURCES task_file_test.cpp LIBS shelly_executor LABEL executor)
target_compile_definitions(task_file_test PRIVATE SHELLY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Every byte prefix of the shipped tasks, and non-finite / huge numbers in every field.
shelly_add_test(task_file_prefix_test SOURCES task_file_prefix_test.cpp LIBS shelly_executor LABEL executor)
target_compile_definitions(task_file_prefix_test PRIVATE SHELLY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The simulated world: scene, head motors, the head camera rendering the world robot.
shelly_add_test(sim_world_test SOURCES sim_world_test.cpp LIBS shelly_executor LABEL executor)

# Grasp candidates for a mug handle (label executor).
shelly_add_test(grasp_candidates_test SOURCES grasp_candidates_test.cpp
                LIBS shelly_executor LABEL executor)

# The look's guard for a mug the planning world cannot hold (ValidateMug, AddMugToWorld).
shelly_add_test(mug_guard_test SOURCES mug_guard_test.cpp LIBS shelly_executor LABEL executor)

# The task runner end to end on the simulated world (label executor).
shelly_add_test(grasp_task_test SOURCES grasp_task_test.cpp LIBS shelly_executor LABEL executor)
target_compile_definitions(grasp_task_test PRIVATE SHELLY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# The visual servo on perturbed simulated worlds (the thesis's noise levels, backlash).
shelly_add_test(visual_servo_test SOURCES visual_servo_test.cpp LIBS shelly_executor LABEL executor)
shelly_add_test(visual_servo_truth_test SOURCES visual_servo_truth_test.cpp LIBS shelly_executor LABEL executor)

# The dense world-collision audit against brute force (label executor).
shelly_add_test(collision_audit_test SOURCES collision_audit_test.cpp LIBS shelly_executor
                LABEL executor)

# `shelly bench grasp` around the runner: tasks, success, aggregation (label executor).
shelly_add_test(grasp_bench_test SOURCES grasp_bench_test.cpp LIBS shelly_executor_bench
                LABEL executor)

# The world robot drawn from a seed: redrawn while its home touches its body or the table.
shelly_add_test(world_draw_test SOURCES world_draw_test.cpp LIBS shelly_executor LABEL executor)

# The visual servo over the issue's grid of noise levels, worlds drawn as the runner draws them.
shelly_add_test(servo_sigma_test SOURCES servo_sigma_test.cpp LIBS shelly_executor LABEL executor)

# The look levels its camera on the table (a tilted camera mount the model does not know).
shelly_add_test(level_camera_test SOURCES level_camera_test.cpp LIBS shelly_executor LABEL executor)
# The look on the bench's scenes, against the task's mug (label executor).
shelly_add_test(look_test SOURCES look_test.cpp LIBS shelly_executor_bench LABEL executor)

# What sigma means: the end-frame reading's scales, checked on independent seeded draws.
shelly_add_test(sigma_end_frames_test SOURCES sigma_end_frames_test.cpp LIBS shelly_executor
                LABEL executor)

# The world draw's rule over the head's range (bench grasp seed 1 task 12 at the literal sigma).
shelly_add_test(world_head_range_test SOURCES world_head_range_test.cpp
                LIBS shelly_executor_bench LABEL executor)

# The transit touching nothing (the screen task, bench seed 1 tasks 10 and 4), and the runner's
# and the bench's audits agreeing on bench task 39 (label executor).
shelly_add_test(transit_test SOURCES transit_test.cpp LIBS shelly_executor_bench LABEL executor)
target_compile_definitions(transit_test PRIVATE SHELLY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The lift: the gears' side first, the take-up's path within the limits, bench seed 1 tasks 10
# and 4 (label executor).
shelly_add_test(lift_test SOURCES lift_test.cpp LIBS shelly_executor_bench LABEL executor)
# The transit observed first and the arm's body margin: bench seed 3 task 8, seed 4 tasks 2,
# 21, 23 (label executor).
shelly_add_test(transit_observe_test SOURCES transit_observe_test.cpp LIBS shelly_executor_bench LABEL executor)
# The servo at the grasp: bench tasks whose fingers went into the mug's body (label executor).
shelly_add_test(grasp_servo_test SOURCES grasp_servo_test.cpp LIBS shelly_executor_bench LABEL executor)
# Kinematic self-calibration from the hand's tags on seeded perturbed worlds (label executor).
shelly_add_test(calibration_test SOURCES calibration_test.cpp LIBS shelly_executor LABEL executor)
# The self-calibration routine through RobotIo on SimWorld (label executor).
shelly_add_test(self_calibration_test SOURCES self_calibration_test.cpp LIBS shelly_executor LABEL executor)
# The runner's `calibrate` step end to end (label executor).
shelly_add_test(calibrate_task_test SOURCES calibrate_task_test.cpp LIBS shelly_executor LABEL executor)
target_compile_definitions(calibrate_task_test PRIVATE SHELLY_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# `calibrate` at the literal sigma: the hand found first, the fit grown, no contact (label executor).
shelly_add_test(calibrate_far_test SOURCES calibrate_far_test.cpp LIBS shelly_executor_bench LABEL executor)
# bench grasp --calibrate: the spec and the refusal-before-motion rule (label executor).
shelly_add_test(calibrate_bench_test SOURCES calibrate_bench_test.cpp LIBS shelly_executor_bench LABEL executor)
# The look with the world camera far from the model (bench grasp at the literal 50 mm / 0.26 rad):
# the head scan, the camera placed on the known table, the mug against the truth (label executor).
shelly_add_test(look_far_test SOURCES look_far_test.cpp LIBS shelly_executor_bench LABEL executor)
# The servo view's fallback: out_of_target_view at the pre-grasp re-measured from a head pose
# the model sees the tag from clear of the robot (bench grasp seed 1 task 35, seed 2 task 12
# at the default noise) (label executor).
shelly_add_test(servo_view_test SOURCES servo_view_test.cpp LIBS shelly_executor_bench LABEL executor)
# The lift's yaw-free fallback where the 6-D tool line from the grasp fails (bench grasp seed 1
# task 35, seed 2 task 12 at the default noise: grasped and lifted, touching nothing) (label
# executor).
shelly_add_test(lift_yaw_free_test SOURCES lift_yaw_free_test.cpp LIBS shelly_executor_bench LABEL executor)
shelly_add_test(registered_look_test SOURCES registered_look_test.cpp LIBS shelly_executor_bench LABEL executor)

# Session 14 claims: ArmErrorBoundM against seeded perturbed worlds; the controller's assumed
# backlash (never the world's `backlash`) end to end (label executor).
shelly_add_test(arm_error_bound_test SOURCES arm_error_bound_test.cpp LIBS shelly_executor LABEL executor)
shelly_add_test(assumed_backlash_test SOURCES assumed_backlash_test.cpp LIBS shelly_executor LABEL executor)
