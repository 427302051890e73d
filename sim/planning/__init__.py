"""Planning a run before its loop: trajectory, timeline, setpoints, the plan.

Modules: ``trajectory`` (pose and twist at t), ``timeline`` (ticks, rates and phase windows, built
once), ``setpoints`` (IK setpoints and rates along the trajectory), ``plan`` (what the loop runs).
"""
