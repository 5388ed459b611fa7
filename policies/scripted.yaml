# Privileged oracle: reads the target's pose from the simulator state and grasps and lifts it.
# It shows that every episode is solvable; it is the default policy of `ood-bench run`.
name: scripted
display_name: Scripted oracle
description: privileged scripted grasp-and-lift policy (reads simulator state)
adapter: scripted
checkpoint: null                  # nothing to load

# Tunables of the oracle (ood_bench/policies/oracle/scripted.py reads them from here; override with --set KEY=VALUE)
hover_m: 0.08  # approach this far above the grasp point before descending
funnel_gain: 1.5  # while approaching, the height above the grasp point is at most gain * horizontal error
lift_m: 0.10  # lift the TCP this far above the grasp point
lift_speed_m: 0.015  # per step, at most
max_translation_m: 0.12  # per-step translation command, at most
max_rotation_rad: 0.5  # per-step rotation command, at most
position_tolerance_m: 0.008  # close once the TCP is this close to the grasp point
rotation_tolerance_rad: 0.15  # descend only once the gripper has turned to within this
close_steps: 5  # gripper +1 for this many steps before lifting
squeeze_while_lifting: true  # keep commanding +1 while lifting
grasp_depth_m: 0.015  # TCP this far below the target's centre ...
table_clearance_m: 0.012  # ... but this far above its bottom at least ...
palm_clearance_m: 0.085  # ... and at most this far below its top (the palm sits ~8.7 cm above the TCP)
grasp_offset_m: [0.0, 0.0]  # TCP offset from the target's centre (base frame x, y) ...
tilt_compensation_m: 0.03  # ... plus this times the approach axis' horizontal part ...
object_in_tool_m: [-0.01, 0.0]  # ... so that the target's centre lands here in the TCP's x, y axes
pitch_base_rad: 0.26  # tilt the approach axis forward (about base y) by this ...
pitch_max_rad: 0.0  # ... plus up to this much more ...
pitch_x0_m: 0.5  # ... growing linearly from this base-frame target x ...
pitch_gain: 5.0  # ... at this rate (1/m) up to pitch_max_rad
yaw_axis: tool  # "tool": turn about the gripper's approach axis; "base": about the vertical
turn_sign: "-"  # a quarter turn about the approach axis goes this way: "+", "-" or "auto" (the smaller turn)
width_tie_m: 0.004  # closing directions this close to the narrowest count as equally narrow
turn_step_deg: 2.5  # candidate closing directions every this many degrees
approach_steps: 30  # at most, per attempt
descend_steps: 12  # at most, per attempt
lift_check_steps: 8  # after this many lift steps, an object not lifted by lift_check_m means a retry ...
lift_check_m: 0.01
empty_check_steps: 2  # ... and so do fingers closed on nothing after this many
empty_finger_qpos: 1.0  # mean finger joint position above which the gripper holds nothing
stall_motion_m: 0.002  # a command that moves the TCP less than this has stalled (IK failure)
stall_hover_drop_m: 0.03  # on a stall while approaching, come in this much lower (or pass this much lower)
success_height_m: 0.025  # object this high above where it settled ...
success_steps: 7  # ... for this many steps: done, hold still ...
terminate_after_hold_steps: 3  # ... and after this many steps of holding predict termination (null: never)
retry: true
retry_min_steps_left: 22  # no retry when fewer steps than this are left
release_steps: 2  # gripper -1 (and back up) for this many steps before a retry
retry_hover_m: 0.05
# Among distractors (ood_bench/policies/oracle/clearance.py: the objects' and the open gripper's shapes, privileged state)
max_grasp_width_m: 0.11  # to keep clear of a neighbour, close across any side up to this wide (open fingers: 0.14) ...
width_cost_per_m: 20.0  # ... at a cost of this many radians of turn per metre of half width more than the narrowest
grasp_clearance_m: [0.03, 0.015, 0.008]  # the open gripper this far from every neighbour at the grasp pose, level by level
avoid_pitch_rad: [0.09, -0.09, -0.17]  # where pitch_base_rad leaves no room: other tilts of the approach axis ...
avoid_shift_m: [0.012, -0.012]  # ... and grasp points shifted this far across the fingers
shift_cost_per_m: 10.0  # a shift costs as much as this many radians of turn per metre
pass_margin_m: 0.012  # while approaching, a gripper part within this of an object in plan view ...
pass_height_m: 0.015  # ... passes at least this far above it
