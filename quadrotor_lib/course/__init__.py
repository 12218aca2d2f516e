"""The quadrotor course on top of the engine (:mod:`quadrotor_lib.engine`).

Model → looping → MPC → simulator → studies:

=======================  =============================================================
:mod:`.model`            :class:`QuadrotorParams` (frozen, course values), dynamics, Jacobians, Hessians
:mod:`.quadrotor`        the quadrotor as an :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem`
:mod:`.looping`          Part 1: the looping design, its problem and :func:`solve_looping`
:mod:`.disturbance`      :class:`PushModel`: the push bound and schedule (simulator and controller)
:mod:`.tightening`       the Bonus: the altitude back-off against the pushes, the recovery it assumes
:mod:`.mpc_settings`     :class:`MPCSettings`, :class:`MPCWeights`, :class:`RecoveryMode`
:mod:`.mpc`              Part 2: :class:`MPCController`, the quadrotor policy on the receding-horizon core
:mod:`.simulator`        the course's ``simulate`` and :func:`fly` → :class:`Flight`
:mod:`.metrics`          :func:`loop_metrics`, the one definition of a completed loop; push excursions
:mod:`.robustness`       many-seed closed-loop studies (:func:`sweep`) on any executor
:mod:`.analysis`         the RTI law as a state feedback (gains), the active bounds of a plan
=======================  =============================================================
"""
