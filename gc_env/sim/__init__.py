"""The simulation: the rig's physics, written once on a batch axis and compiled.

* :mod:`gc_env.sim.params`: :class:`~gc_env.sim.params.PlantParams` (every parameter with its unit and source)
  and :class:`~gc_env.sim.params.Randomization` (the training rigs' spread);
* :mod:`gc_env.sim.friction`: the pulley's Stribeck friction with stiction;
* :mod:`gc_env.sim.dynamics`: the compiled plant step (cable segments, pulley, motor, sensors);
* :mod:`gc_env.sim.plant`: :class:`~gc_env.sim.plant.PlantBatch`, N rigs stepped together by one kernel;
* :mod:`gc_env.sim.scenarios`: the external forces and motions an episode plays;
* :mod:`gc_env.sim.reward`: the reward the kernel evaluates with the step;
* :mod:`gc_env.sim.linear`: the linear models (transfer functions, state space, modal fits) of the same plant.
"""
