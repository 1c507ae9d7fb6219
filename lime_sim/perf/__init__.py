"""``lime-sim perf``: the timing benchmarks (render, plan, policy, serve).

Each one exercises several layers at once (a scene, a robot, a planner, the episode loop, a policy, a
server), so they sit at the top of the package beside :mod:`lime_sim.cli`, never inside the layers they time.
"""
