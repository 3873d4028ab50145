from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

from shared.errors import GaitFileError
from shared.gaitfile import (
    MAX_COMPONENTS,
    SCHEMA_PATH,
    FourierForm,
    GaitFile,
    SerpentoidForm,
    check_gait_for_robot,
    dump_gait,
    gait_json_schema,
    load_gait,
    parse_gait,
    save_gait,
)
from shared.robot import load_robot


def _text(data: dict[str, Any]) -> str:
    return json.dumps(data)


def test_example_round_trips(example_gait_dict: dict[str, Any], tmp_path: Path) -> None:
    gait = parse_gait(_text(example_gait_dict))
    assert isinstance(gait.form, FourierForm)
    assert gait.n_components == 2
    assert gait.joint_names == load_robot("eels").joint_names
    path = tmp_path / "g.json"
    save_gait(gait, path)
    assert load_gait(path) == gait
    assert path.read_text() == dump_gait(gait)
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind


def test_committed_schema_matches_the_models() -> None:
    assert SCHEMA_PATH.read_text() == gait_json_schema(), (
        "shared/gait.schema.json is stale: regenerate with `python -m shared.gaitfile --write`"
    )


def test_schema_forbids_unknown_fields_everywhere() -> None:
    schema = json.loads(gait_json_schema())
    assert schema["additionalProperties"] is False
    for name, definition in schema["$defs"].items():
        assert definition.get("additionalProperties") is False, name


def test_serpentoid_form(example_gait_dict: dict[str, Any]) -> None:
    data = copy.deepcopy(example_gait_dict)
    names = [j["joint"] for j in data["form"]["joints"]]
    data["form"] = {
        "kind": "serpentoid",
        "omega_t": math.pi,
        "omega_s": 2 * math.pi / 10,
        "joints": [{"joint": n, "amplitude": 0.5, "offset": 0.0, "phase": 0.0} for n in names],
    }
    data["duration"] = 30.0
    gait = parse_gait(_text(data))
    assert isinstance(gait.form, SerpentoidForm)
    assert gait.n_components == 1
    assert gait.duration == 30.0


def _set(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    data = copy.deepcopy(data)
    target: Any = data
    parts = path.split(".")
    for part in parts[:-1]:
        target = target[int(part)] if part.isdigit() else target[part]
    last = parts[-1]
    if last.isdigit():
        target[int(last)] = value
    else:
        target[last] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        ("form.joints.3.components.0.frequency_hz", -0.5, "frequency_hz"),
        ("form.joints.3.components.0.amplitude", -0.1, "amplitude"),
        ("form.joints.0.offset", "0.1", "offset"),
        ("form.joints.0.offset", True, "offset"),
        ("ramp_in", -1.0, "ramp_in"),
        ("duration", "forever", "duration"),
        ("duration", 0.0, "duration"),
        ("schema_version", 3, "schema_version"),
        ("gait_id", "has space", "gait_id"),
        ("robot.description_hash", "md5:abc", "description_hash"),
        ("form.kind", "spline", "form"),
        ("form.joints.1.joint", "twist_00", "joint names repeat"),
        # A phase is an angle within one turn either way: a huge one rounds sin() to noise.
        ("form.joints.3.components.1.phase", -1.2e16, "phase"),
        ("form.joints.3.components.1.phase", 6.3, "phase"),
    ],
)
def test_invalid_values_name_the_field(
    example_gait_dict: dict[str, Any], path: str, value: Any, field: str
) -> None:
    with pytest.raises(GaitFileError, match=field) as caught:
        parse_gait(_text(_set(example_gait_dict, path, value)), source="g.json")
    message = str(caught.value)
    assert message.startswith("g.json: ")
    assert "\n" not in message


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_inf_are_refused(example_gait_dict: dict[str, Any], literal: str) -> None:
    text = _text(example_gait_dict).replace('"offset": 0.0', f'"offset": {literal}', 1)
    assert literal in text
    with pytest.raises(GaitFileError, match=r"form\.fourier\.joints\.0\.offset.*finite"):
        parse_gait(text)


def test_unknown_fields_are_refused(example_gait_dict: dict[str, Any]) -> None:
    with pytest.raises(GaitFileError, match="speed_hack"):
        parse_gait(_text(dict(example_gait_dict, speed_hack=1)))
    nested = _set(example_gait_dict, "form.joints.0.components.0.gain", 2.0)
    with pytest.raises(GaitFileError, match=r"components\.0\.gain"):
        parse_gait(_text(nested))


def test_k_over_the_cap_is_refused(example_gait_dict: dict[str, Any]) -> None:
    many = [{"amplitude": 0.0, "frequency_hz": 1.0, "phase": 0.0}] * (MAX_COMPONENTS + 1)
    with pytest.raises(GaitFileError, match=r"joints\.0\.components.*at most 256"):
        parse_gait(_text(_set(example_gait_dict, "form.joints.0.components", many)))
    at_cap = _set(example_gait_dict, "form.joints.0.components", many[:MAX_COMPONENTS])
    assert parse_gait(_text(at_cap)).n_components == MAX_COMPONENTS


def test_wrong_joint_count_and_order_for_the_robot(example_gait_dict: dict[str, Any]) -> None:
    robot = load_robot("eels")
    check_gait_for_robot(parse_gait(_text(example_gait_dict)), robot)
    short = copy.deepcopy(example_gait_dict)
    short["form"]["joints"] = short["form"]["joints"][:19]
    with pytest.raises(GaitFileError, match="gait has 19 joints, robot eels has 20"):
        check_gait_for_robot(parse_gait(_text(short)), robot)
    swapped = copy.deepcopy(example_gait_dict)
    joints = swapped["form"]["joints"]
    joints[0], joints[1] = joints[1], joints[0]
    with pytest.raises(GaitFileError, match=r"form\.joints\.0\.joint: 'bend_00'"):
        check_gait_for_robot(parse_gait(_text(swapped)), robot)


def test_other_robot_or_changed_description_is_refused(
    example_gait_dict: dict[str, Any], gait_dict_for: Any
) -> None:
    gait = parse_gait(_text(example_gait_dict))
    with pytest.raises(GaitFileError, match=r"robot\.name: gait is for 'eels', not 'seels'"):
        check_gait_for_robot(gait, load_robot("seels"))
    stale = _set(example_gait_dict, "robot.description_hash", "sha256:" + "0" * 64)
    with pytest.raises(GaitFileError, match=r"robot\.description_hash"):
        check_gait_for_robot(parse_gait(_text(stale)), load_robot("eels"))
    check_gait_for_robot(parse_gait(_text(gait_dict_for("seels"))), load_robot("seels"))


def test_certificate_must_cover_the_same_joints(example_gait_dict: dict[str, Any]) -> None:
    names = [j["joint"] for j in example_gait_dict["form"]["joints"]]
    bounds = [
        {"joint": n, "max_abs_position": 1.0, "max_abs_velocity": 1.0, "max_abs_acceleration": 1.0}
        for n in names
    ]
    certificate = {
        "certified_at": "2026-12-13T00:00:00Z",
        "code_version": "test",
        "bounds": bounds,
        "checks": [
            {
                "name": "position",
                "passed": True,
                "value": 1.0,
                "limit": 1.4,
                "margin": 0.1,
                "unit": "rad",
            }
        ],
        "replay": {
            "duration": 30.0,
            "distance": 12.0,
            "speed": 0.4,
            "lateral_divergence": 0.5,
            "peak_torque": 120.0,
            "max_tracking_error": 0.05,
            "guard_clamps": 0,
        },
    }
    certified = parse_gait(_text(dict(example_gait_dict, certificate=certificate)))
    assert certified.certificate is not None
    assert certified.certificate.replay.guard_clamps == 0
    wrong = copy.deepcopy(certificate)
    wrong["bounds"] = bounds[:-1]
    with pytest.raises(GaitFileError, match=r"certificate\.bounds"):
        parse_gait(_text(dict(example_gait_dict, certificate=wrong)))


def test_gait_is_frozen(example_gait_dict: dict[str, Any]) -> None:
    gait: GaitFile = parse_gait(_text(example_gait_dict))
    with pytest.raises(ValueError, match="frozen"):
        gait.ramp_in = 0.0  # type: ignore[misc]


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(GaitFileError, match="cannot read gait file"):
        load_gait(tmp_path / "none.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(GaitFileError, match=r"broken\.json"):
        load_gait(broken)


def test_a_field_name_with_control_characters_stays_on_one_line(
    example_gait_dict: dict[str, Any],
) -> None:
    data = dict(example_gait_dict, **{"evil\nname\x91": 1})
    with pytest.raises(GaitFileError) as caught:
        parse_gait(_text(data), source="g.json")
    assert "\n" not in str(caught.value) and "evil\\nname\\x91" in str(caught.value)


def test_the_command_law_is_kept_and_a_position_law_file_stays_as_it_was(
    example_gait_dict: dict[str, Any],
) -> None:
    position = parse_gait(_text(example_gait_dict))
    assert position.command_law == "position"
    assert "command_law" not in json.loads(dump_gait(position))  # a version 1 file, unchanged
    committed = Path(__file__).resolve().parents[2] / "studio/zoo/gaits/eels-smooth-k4h-cma.json"
    assert dump_gait(load_gait(committed)) == committed.read_text()
    feedforward = parse_gait(
        _text(dict(example_gait_dict, schema_version=2, command_law="rate_feedforward"))
    )
    assert json.loads(dump_gait(feedforward))["command_law"] == "rate_feedforward"
    assert parse_gait(dump_gait(feedforward)) == feedforward


def test_a_command_law_other_than_position_needs_schema_2(
    example_gait_dict: dict[str, Any],
) -> None:
    with pytest.raises(GaitFileError, match=r"command_law.*schema_version 2"):
        parse_gait(_text(dict(example_gait_dict, schema_version=1, command_law="rate_feedforward")))
    with pytest.raises(GaitFileError, match="command_law"):
        parse_gait(_text(dict(example_gait_dict, schema_version=2, command_law="torque")))
