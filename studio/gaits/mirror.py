"""A gait's time-reversed mirror image: the same motion seen in a mirror and run backwards in time,
a second start for a steered gait.

Mirrored in the vertical plane through the straight chain at rest (x along the chain, z up), a
rotation about an axis in that plane (x: a twist; z: a yaw bend) turns the other way and one
about y (a pitch bend) the same way, so the mirror image of φ_j(t) is s_j·φ_j(t) with s_j = −1
for the joints about x or z and +1 for those about y.  The mirror image travels to the body's
other side; run backwards in time, φ_j(−t), it travels back.  So the mirror image run backwards,

    φ'_j(t) = s_j · φ_j(−t),

goes the way the gait goes, while everything the gait's ramp-in does turns the other way: the
bend-twist sidewinder's twists settle at −offset and roll its links the other way, so over the
ramp-in the searched EELS formula's body yaws −16.9° instead of +6.8° (``docs/results.md``).
A robot that must turn onto a line on one side then starts nearer to it with one of the two
(``onboard.steering.choose_start``).  The image is a different formula on the same robot, not a
symmetry of its physics (friction and inertia do not reverse in time): it needs its own
steering calibration and its own certificate, which ``snakegait-studio steer --mirror`` gives.

Every |φ|, |φ̇| and |φ̈| the image reaches, the gait reaches: the proved bounds carry over on
joints whose limits are symmetric; certification checks them anyway.
"""

from __future__ import annotations

import math

import numpy as np

from shared.gaiteval import GaitCoefficients, coefficients
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.errors import StudioError
from studio.gaits.pipeline import derived_gait


def mirror_signs(robot: RobotDescription) -> np.ndarray:
    """s_j per joint, in the description's order: −1 about x or z, +1 about y.  Raises
    StudioError for a joint about any other axis (its mirror image is no rotation about it)."""
    signs = []
    for joint in robot.joints:
        axis = tuple(float(a) for a in joint.axis)
        if abs(axis[1]) == 0.0:
            signs.append(-1.0)
        elif axis[0] == 0.0 and axis[2] == 0.0:
            signs.append(1.0)
        else:
            raise StudioError(
                f"joint {joint.name}: axis {axis} is neither in the chain's vertical plane nor "
                "across it, so its mirror image is no rotation about the same axis"
            )
    return np.array(signs)


def mirror_image(gait: GaitFile, robot: RobotDescription) -> GaitFile:
    """``gait``'s time-reversed mirror image (module text), a fourier gait of the same robot,
    ramps, duration and provenance, uncertified and without a steering block (calibrate it
    afresh).  Raises StudioError when the robot's joints do not allow it or the gait is for
    another robot."""
    if [j.joint for j in gait.form.joints] != list(robot.joint_names):
        raise StudioError(f"gait {gait.gait_id!r} is not for {robot.name} in its joint order")
    c = coefficients(gait)
    signs = mirror_signs(robot)
    # φ(−t) = o + Σ a sin(−ωt + p) = o + Σ a sin(ωt + π − p); the sign s: + π where s = −1.
    flip = (signs < 0)[:, None]
    phase = np.where(flip, -c.phase, math.pi - c.phase)
    image = GaitCoefficients(
        offset=signs * c.offset,
        amplitude=c.amplitude.copy(),
        frequency_hz=c.frequency_hz.copy(),
        phase=phase,
    )
    what = f"time-reversed mirror image of {gait.gait_id} (studio.gaits.mirror)"
    return derived_gait(gait, robot, image, "-mirror", what)
