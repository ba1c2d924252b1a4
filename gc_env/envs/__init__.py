"""The Gymnasium environments over the simulation.

* :mod:`gc_env.envs.env`: :class:`~gc_env.envs.env.GravityCompensationEnv` (``gc_env/GravityCompensation-v0``);
* :mod:`gc_env.envs.vector_env`: :class:`~gc_env.envs.vector_env.GravityCompensationVectorEnv`, N rigs in one
  batch (``gym.make_vec``), the same kernel as the single env;
* :mod:`gc_env.envs.render`: the matplotlib drawing of the rig.

The residual env, built on the controllers of :mod:`baselines`, lives there: :mod:`baselines.residual_env`.
"""
