"""The generic optimal-control engine: it knows no quadrotor.

Problem → solver → receding horizon, each importing only the ones before it:

=======================  =============================================================
:mod:`.checks`           argument checks shared by every module (messages name the argument)
:mod:`.cost`             :class:`TrackingCost`: the quadratic tracking cost's value, gradient, Hessian blocks
:mod:`.ocp`              :class:`OptimalControlProblem`: any discrete-time system, bounds, soft state bounds
:mod:`.solver`           :func:`solve_sqp` → :class:`SQPResult`: the SQP and its QP methods
:mod:`.receding_horizon` :class:`RecedingHorizon`: the receding-horizon loop any system can use
:mod:`.parallel`         :func:`map_chunks`: an ordered parallel map of any task on any executor
:mod:`.examples`         example systems (pendulum, cart-pole; :mod:`.examples_jacobians`: acrobot,
                         unicycle, Van der Pol) for the tests and the benchmarks
=======================  =============================================================
"""
