"""Names every Watschel package shares: joints, IK variables, legs, topics. No ROS import.

Joint order everywhere: [δ11, δ12, δ21, δ22] (index 1 right, 2 left; j = 1 upper, j = 2 lower).
"""
JOINT_NAMES = ("right_hip_joint", "right_knee_joint", "left_hip_joint", "left_knee_joint")
POSE_NAMES = ("hip_z", "alpha", "stepp_diff_1", "stepp_diff_2")  # the IK variables (paper Fig. 4)
LEG_NAMES = ("right", "left")  # leg index i = 1, 2

TOPIC = "keyframe_sequence"            # joint space: JOINT_NAMES (rad)
TASK_TOPIC = "task_keyframe_sequence"  # task space: POSE_NAMES (m, rad, m, m)
