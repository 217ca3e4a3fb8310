# armd's state, one sample per control cycle. Joints 1, 2, 3; angles rad, speeds rad/s,
# accelerations rad/s^2, torques N.m, positions inches.
uint64 seq              # cycle counter: +1 per cycle, from 0 at the daemon's start
uint64 t_ns             # the cycle's deadline, ns, CLOCK_MONOTONIC (also the log time)
float64 t               # seconds since the segment's first sample
uint32 mode             # 0 disabled, 1 hold, 2 tracking, 3 moving, 4 faulted, 5 e-stopped
uint32 controller       # 0 off, 1 pd, 2 pid, 3 pid-ff, 4 model-ff, 5 ctc
float64[3] q            # measured joint angles
float64[3] qd           # estimated joint speeds
float64[3] q_des        # desired joint angles
float64[3] qd_des       # desired joint speeds
float64[3] qdd_des      # desired joint accelerations
float64[3] tau          # commanded torques after saturation
armd_msgs/Xyz tip       # tip position FK(q)
armd_msgs/Xyz tip_des   # desired tip position FK(q_des)
float64 wake_latency_us # how late the cycle woke after its deadline, us
float64 cycle_us        # wall-clock time of the previous cycle (preemption included), us
float64 cycle_cpu_us    # CPU time of the control thread in the previous cycle, us
uint64 overruns         # deadlines missed since the daemon started
uint64 setpoints_rejected # setpoints rejected since the daemon started
uint32 traj_buffered    # trajectory points waiting in the daemon's buffer
uint32 faults           # latched fault bits
uint32 flags            # flag bits of this cycle
================================================================================
MSG: armd_msgs/Xyz
float64 x
float64 y
float64 z
