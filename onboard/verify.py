"""Refuse any gait that is not signed, certified and safe for the robot this daemon drives.

The order matters and is the contract (``snakegait-onboard verify`` and the start of ``run``):

1. read once: a gait file is small; it is read in one open, at most :data:`MAX_GAIT_BYTES`
   + 1 bytes, and anything longer is refused; every step below works on those bytes;
2. signature: ``GAIT.minisig`` verifies against a trusted key in the key directory (key id
   selects it, never one listed in the directory's ``revoked`` file; a directory or key file
   others may write is refused; global signature; the trusted comment names this gait id,
   robot, schema);
3. schema: the file parses under the gait schema;
4. robot: its robot name and description hash match the description the daemon drives;
5. certificate: present, and its claimed bounds are no smaller than the bounds re-derived here
   from the coefficients with the shared proved bounds (``shared.gaiteval.gait_bounds``: the
   analytic ones, tightened by sampling one period when the gait has an exact period; for a
   gait with a steering block, those of every admissible steering input,
   ``shared.steering.envelope_bounds``); a gait that requires steering needs an IMU;
6. limits: the re-derived bounds fit inside the robot's envelope (limits less margins; twist
   within ±(2π − margin)) and the set-point rate limit;
7. span: the certificate's closed-loop replay covered the whole run the file asks for (a gait
   of 30 s whose replay covered 17 s is refused: the tracking, torque and clamp checks said
   nothing of the rest).  A periodic gait runs at most its certified span
   (:attr:`~shared.gaitfile.GaitFile.certified_span`; the executor ends it there).

Any failure raises :class:`VerifyError` with one line naming the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from shared.errors import GaitFileError, SignatureError, SnakegaitError
from shared.gaiteval import GaitBounds
from shared.gaitfile import Certificate, GaitFile
from shared.gaitsig import verify_gait
from shared.minisign import Verified, load_revoked, load_trusted_keys
from shared.robot import RobotDescription
from shared.steering import envelope_bounds

MAX_GAIT_BYTES = 1024 * 1024  # a K = 256, 20-joint gait is ~1 MB of JSON at most
_SLACK = 1e-9  # rad, rad/s: float noise between the studio's and the robot's arithmetic


class VerifyError(SnakegaitError):
    """The gait may not run on this robot; the message says why."""


@dataclass(frozen=True)
class VerifiedGaitReport:
    gait: GaitFile
    signature: Verified
    bounds: GaitBounds

    def summary(self) -> str:
        form = self.gait.form.kind
        lines = [
            f"gait {self.gait.gait_id}: {form}, K = {self.gait.n_components}, "
            f"robot {self.gait.robot.name}, command law {self.gait.command_law}, "
            f"signed by key {self.signature.key_id_hex}",
            f"{'joint':<10} {'max|φ| rad':>11} {'max|φ̇| rad/s':>13} {'max|φ̈| rad/s²':>14}",
        ]
        for name, p, v, a in zip(
            self.gait.joint_names,
            self.bounds.max_abs_position,
            self.bounds.max_abs_velocity,
            self.bounds.max_abs_acceleration,
            strict=True,
        ):
            lines.append(f"{name:<10} {p:>11.4f} {v:>13.4f} {a:>14.4f}")
        return "\n".join(lines)


def verify_gait_file(
    path: str | Path, keys_dir: str | Path, robot: RobotDescription
) -> VerifiedGaitReport:
    """Run every check above; raises VerifyError (one line) on the first that fails."""
    path = Path(path)
    try:
        keys = load_trusted_keys(keys_dir)
        revoked = load_revoked(keys_dir)
        verified = verify_gait(path, keys, robot, MAX_GAIT_BYTES, revoked)
    except (SignatureError, GaitFileError) as exc:
        raise VerifyError(str(exc)) from exc
    gait = verified.gait
    certificate = gait.certificate
    if certificate is None:
        raise VerifyError(f"{path}: not certified (no certificate); run snakegait-studio certify")
    span = gait.certified_span
    if isinstance(gait.duration, float) and span is not None and span < gait.duration - 1e-6:
        raise VerifyError(
            f"{path}: its certificate's replay covered {span:.2f} s of gait, but the file runs "
            f"{gait.duration:.2f} s; certify it over its whole duration"
        )
    if gait.steering is not None and gait.steering.required and robot.imu is None:
        raise VerifyError(
            f"{path}: the gait requires steering on heading, and robot {robot.name} names no IMU"
        )
    derived = envelope_bounds(gait, robot.control.command_rate_hz)
    _check_claims(path, certificate, derived)
    _check_limits(path, robot, derived)
    return VerifiedGaitReport(gait=gait, signature=verified.signature, bounds=derived)


def _check_claims(path: Path, certificate: Certificate, derived: GaitBounds) -> None:
    for index, claim in enumerate(certificate.bounds):
        pairs = (
            ("max_abs_position", claim.max_abs_position, derived.max_abs_position[index]),
            ("max_abs_velocity", claim.max_abs_velocity, derived.max_abs_velocity[index]),
            (
                "max_abs_acceleration",
                claim.max_abs_acceleration,
                derived.max_abs_acceleration[index],
            ),
        )
        for field, claimed, actual in pairs:
            if claimed + _SLACK < actual:
                raise VerifyError(
                    f"{path}: certificate.bounds.{index}.{field} claims {claimed:.6g} for "
                    f"{claim.joint}, the coefficients reach {actual:.6g}"
                )


def _check_limits(path: Path, robot: RobotDescription, derived: GaitBounds) -> None:
    lowest, highest = derived.lowest, derived.highest
    lower, upper = robot.safe_position_limits()
    rates = robot.velocity_limits()
    for index, joint in enumerate(robot.joints):
        if lowest[index] < lower[index] - _SLACK or highest[index] > upper[index] + _SLACK:
            what = "twist" if joint.kind == "twist" else "position"
            raise VerifyError(
                f"{path}: {joint.name} may reach [{lowest[index]:+.4f}, {highest[index]:+.4f}] "
                f"rad, outside its {what} envelope [{lower[index]:+.4f}, {upper[index]:+.4f}]"
            )
        if derived.max_abs_velocity[index] > rates[index] + _SLACK:
            raise VerifyError(
                f"{path}: {joint.name} may move at {derived.max_abs_velocity[index]:.4f} rad/s, "
                f"over its set-point rate limit {rates[index]:.4f} rad/s"
            )
