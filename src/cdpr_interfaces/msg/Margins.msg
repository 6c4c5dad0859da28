# Kinematic-stability margins of the platform at one pose (Mishra, Metillon, Caro, ICRA 2021, §III).
# header.stamp: time of the pose the margins belong to; header.frame_id: base frame ("cdpr_base").
# Inside PlanPath responses the header is left empty (the index in the array matches the path).
std_msgs/Header header

float64 capacity        # capacity margin gammaC normalized by 2*r*t_max (the paper's; dimensionless, NOT an upper bound); < 0 = not wrench-feasible
float64 capacity_raw    # capacity margin gammaC [N]: HSM signed distance in the homogenized wrench space (moments divided by r)
float64 dexterity       # dexterity margin gammaD = 1/cond(J), J = W^T, in [0, 1]
float64 global_index    # gamma = capacity + dexterity (eq. 17)
bool wrench_feasible    # capacity_raw >= 0: the task wrench set lies inside the available wrench set
string wrench_space     # space of gammaC: "full" (6-D) or "task" (fx, fy, fz, mz: the planner's yaw-mode DoF); gammaD is always 6-D
