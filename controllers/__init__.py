"""Per-joint servos, feedforward and gain design. Never imports ``sim/``."""

from ikservo._namespace import check_name

check_name(__name__, "ikservo.controllers")
