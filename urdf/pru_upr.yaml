# Loop closures of the 2PRU-UPR tree (format of Gepetto's example-parallel-robots).
# Each pair of frames is welded (6D): limbs 1 and 2 close onto the platform.
closed_loop: [['end_1', 'platform_a1'], ['end_2', 'platform_a2']]
type: ['6d', '6d']
name_mot: ['slider_1_joint', 'slider_2_joint', 'piston_3_joint']
joint_name: []
joint_type: []
