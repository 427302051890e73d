"""Scenario overrides shared by the sim tests."""

SHORT_FLAGS = ["--set", "duration=1.2"]  # `ikservo run`: the approach and a little of the path
# a 100 kN push on the tool: the arm is thrown past its joint speed bound (a divergence)
KICK = 'disturbance=[{type="wrench", time=0.3, duration=0.02, force=[0.0, 0.0, -1e5]}]'
