"""Planning a way to a point on a gait's turning circles, for waypoint following
(``onboard.steering.Steerer.follow_waypoints``): the circles the calibration's tightest
constant-u turns give each way, and the shorter of turning left or right onto the tangent
through the point, or, when the point is inside the circle it would turn on, straight on until
it is not and then round (the way a car takes a corner tighter than it can turn).  Units: m,
rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.gaitfile import Steering

# The turning circles a waypoint is planned on: the calibration's tightest constant-u turn,
# widened by this much, as the loop reaches full authority only after its shaper's ramp and
# the heading's averaging.
TURN_MARGIN = 1.25
# rad: the turn asked of the controller at most (an error below π, so its wrap cannot flip
# the direction a plan turns in), and how far past the tangent a plan may turn back.
MOST_TURN = 0.6 * math.pi
TURN_BACK = math.radians(30.0)
SWITCH_MARGIN = 1.0  # m a path the other way must save before a plan changes its direction


@dataclass(frozen=True)
class TurnCircles:
    """The turning radius a plan assumes each way, m (inf: the gait does not turn that way)."""

    left: float  # counter-clockwise
    right: float

    @classmethod
    def of(cls, steering: Steering) -> TurnCircles | None:
        """From the calibration (speed / turn rate at its tightest point each way, widened by
        ``TURN_MARGIN``); None without a calibration that turns at least one way."""
        left = [p.speed / p.turn_rate for p in steering.calibration if p.turn_rate > 0]
        right = [p.speed / -p.turn_rate for p in steering.calibration if p.turn_rate < 0]
        if not (left or right):
            return None
        return cls(
            TURN_MARGIN * min(left) if left else math.inf,
            TURN_MARGIN * min(right) if right else math.inf,
        )

    def radius(self, side: int) -> float:
        return self.left if side > 0 else self.right


@dataclass(frozen=True)
class PointPlan:
    """How to reach a point on a turning circle: turn ``side`` (+1 left, −1 right) by ``turn``
    rad now, then straight on; or, with ``straight_first``, straight on until the point leaves
    the circle, then turn.  ``length``: m of path."""

    side: int
    turn: float
    straight_first: bool
    length: float


def plan_to_point(
    forward: float, left: float, circles: TurnCircles, keep: int | None = None
) -> PointPlan:
    """The shorter of the two ways (left, right) to pass through the point ``forward``,
    ``left`` m in the frame of travel, turning on ``circles``, heading free at the point:
    an arc then a straight (the point outside that circle), or a straight then an arc (the
    point inside it: the robot must first leave it, as a car does a tight corner).  A plan
    that turns ``keep``'s way stays unless the other saves ``SWITCH_MARGIN`` m (no dithering
    between two near-equal loops)."""
    plans = []
    for side in (1, -1):
        radius = circles.radius(side)
        if not math.isfinite(radius):
            continue
        wx, wy = forward, left - side * radius  # the point from the circle's centre
        distance = math.hypot(wx, wy)
        if distance >= radius:  # arc onto the tangent through the point, then straight
            heading = math.atan2(wy, wx) + side * math.asin(radius / distance)
            turn = (side * heading) % (2.0 * math.pi)
            if turn > 2.0 * math.pi - TURN_BACK:  # just past the tangent: turn back a little
                turn -= 2.0 * math.pi
            tangent = math.sqrt(distance * distance - radius * radius)
            plans.append(PointPlan(side, turn, False, radius * abs(turn) + tangent))
        else:  # straight until the point lies on the circle, then round it
            ahead = forward + math.sqrt(radius * radius - wy * wy)
            start = math.atan2(-side * radius, 0.0)  # the robot, seen from the centre then
            arc = (side * (math.atan2(wy, forward - ahead) - start)) % (2.0 * math.pi)
            plans.append(PointPlan(side, 0.0, True, ahead + radius * arc))
    if not plans:
        raise ValueError("no finite turning radius to plan on")
    best = min(plans, key=lambda plan: plan.length)
    kept = [plan for plan in plans if plan.side == keep]
    if kept and kept[0].length <= best.length + SWITCH_MARGIN:
        return kept[0]
    return best
