"""Contact and CoG estimator components: exactness against the plant, validity handling."""

import math

import numpy as np
import pytest

from hfcosim.fmu import build as fmubuild
from hfcosim.cosim.component import Component
from hfcosim.fmu.component import FMUComponent
from hfcosim.cosim.master import Connection, System
from hfcosim.errors import ConfigError
from hfcosim.estimation.components import THESIS_POSTURES, ArmKinematics, CogEstimator, ContactEstimator
from hfcosim.estimation.sensor import WRENCH_PORTS

JOINTS = ("qA", "qB", "qD", "qE", "qH")


@pytest.fixture(scope="module")
def fmu_file():
    return fmubuild.fmu_path("DualArmHold")


def plant(fmu_file, **parameters):
    """Outputs of the DualArmHold FMU at t = 0 (inputs dq_shoulder, dq_elbow given as parameters here)."""
    inputs = {k: parameters.pop(k, 0.0) for k in ("dq_shoulder", "dq_elbow")}
    fmu = FMUComponent("arms", fmu_file, parameters)
    fmu.bind(np.array([inputs["dq_shoulder"], inputs["dq_elbow"]]), np.zeros(len(fmu.outputs)))
    try:
        fmu.setup(0.0, 1e-3)
        fmu.output(0.0)
        return dict(zip(fmu.outputs, fmu.y.tolist()))
    finally:
        fmu.close()


def arm_inputs(y, s):
    return [y[f"{s}_{p}"] for p in WRENCH_PORTS], [y[f"{s}_{j}"] for j in JOINTS]


@pytest.mark.parametrize("parameters", [
    dict(mode=1.0, u=0.1), dict(mode=1.0, u=0.25, cog_offset=-0.12),
    dict(mode=1.0, u=0.18, dq_shoulder=0.35, dq_elbow=-0.35, sensor_roll=0.7),
    dict(mode=2.0, cog_offset=0.05), dict(mode=2.0, cog_offset=0.02, dq_shoulder=0.3, sensor_roll=-0.4),
    dict(mode=2.0, dq_shoulder=-0.5),
])
def test_noise_free_chain_is_exact(fmu_file, parameters):
    """Sensor wrench -> contacts -> CoG reproduces the plant's truth to 1e-12 m, also while
    lifting (the two-contact normals are fixed in H and turn with the arm) and with a rolled
    sensor mount."""
    y = plant(fmu_file, **dict(parameters))
    contacts = int(parameters["mode"])
    roll = parameters.get("sensor_roll", 0.0)
    arms = {}
    for side, s in (("right", "R"), ("left", "L")):
        est = ContactEstimator(f"c{s}", side, contacts=contacts, sensor_roll=roll)
        valid, reason, values, residual = est.estimate(*arm_inputs(y, s))
        assert valid, reason
        truth = []
        for k in ("A", "B") if contacts == 2 else ("B",):
            truth += [y[f"{s}_p{k}_{c}"] for c in "xyz"] + [y[f"{s}_f{k}_{c}"] for c in "xyz"]
        assert values == pytest.approx(truth, abs=1e-12)
        assert residual < 1e-12
        arms[side] = values
    cog = CogEstimator("cog", contacts=contacts)
    valid, reason, values = cog.estimate(arms["right"], arms["left"])
    assert valid, reason
    estimates = np.array(values[:9 if contacts == 1 else 21]).reshape(-1, 3)
    assert np.abs(estimates - [y["cog_x"], y["cog_y"], y["cog_z"]]).max() < 1e-12
    assert values[-2] < 1e-10  # moment residual
    assert values[-1] == pytest.approx(0.0, abs=1e-10)  # force residual |F_R + F_L - M g|


def test_a_wrong_kinematic_model_is_not_exact(fmu_file):
    """The exactness above is not automatic: a sensor-roll error of 1 deg moves the estimate."""
    y = plant(fmu_file, mode=2.0, sensor_roll=0.3)
    est = ContactEstimator("c", "right", contacts=2, sensor_roll=0.3 + math.radians(1.0))
    _, _, values, _ = est.estimate(*arm_inputs(y, "R"))
    assert np.abs(np.array(values[6:9]) - [y[f"R_pB_{c}"] for c in "xyz"]).max() > 1e-3


class Player(Component):
    undefined_outputs = "*"  # plays NaN and inf on purpose
    stateful = False

    def __init__(self, name, ports, rows):
        super().__init__(name, [], ports, feedthrough=False)
        self.rows = rows

    def setup(self, t0, h):
        self.k = 0

    def output(self, t):
        self.y[:] = self.rows[min(self.k, len(self.rows) - 1)]
        self.k += 1


def test_contact_estimator_flags_degenerate_input_holds_and_counts(fmu_file):
    y = plant(fmu_file, mode=1.0, u=0.1)
    wrench, q = arm_inputs(y, "R")
    good = wrench + [1.0] + q
    rows = [good, [0.0] * 6 + [1.0] + q, [math.nan] + wrench[1:] + [1.0] + q, good[:6] + [0.0] + q,
            wrench + [1.0] + [math.inf] + q[1:], [0.0, 0.0, 0.3, 0, 0, 0] + [1.0] + q, good]
    est = ContactEstimator("c", "right", contacts=1)
    src = Player("src", WRENCH_PORTS + ("valid",) + JOINTS, rows)
    conns = [Connection(("src", p), ("c", p)) for p in src.outputs]
    with System([src, est], conns, 0.0, (len(rows) - 1) * 1e-3, 1e-3) as system:
        result = system.run()
    assert result.status == "complete"
    assert result.column("c.valid").tolist() == [1, 0, 0, 0, 0, 0, 1]
    outputs = np.column_stack([result.column(f"c.{p}") for p in est.outputs])
    assert np.isfinite(outputs).all()
    assert (outputs[1:6, :6] == outputs[0, :6]).all()  # the last valid estimate is held
    m = est.metrics()
    assert m["c.samples"] == 7 and m["c.invalid_samples"] == 5
    reasons = " | ".join(m["c.invalid_reasons"])
    for text in ("not above min_force", "must be finite", "input not valid", "joint angles not finite"):
        assert text in reasons
    assert m["c.first_invalid"]["t"] == pytest.approx(1e-3)


def test_cog_estimator_propagates_validity(fmu_file):
    y = plant(fmu_file, mode=1.0, u=0.1)
    right = [y[f"R_pB_{c}"] for c in "xyz"] + [y[f"R_fB_{c}"] for c in "xyz"]
    left = [y[f"L_pB_{c}"] for c in "xyz"] + [y[f"L_fB_{c}"] for c in "xyz"]
    cog = CogEstimator("cog", contacts=1)
    rows = [right + [1.0] + left + [1.0], right + [0.0] + left + [1.0], right + [1.0] + [0.0] * 6 + [1.0]]
    src = Player("src", cog.inputs, rows)
    conns = [Connection(("src", p), ("cog", p)) for p in cog.inputs]
    with System([src, cog], conns, 0.0, 2e-3, 1e-3) as system:
        result = system.run()
    assert result.column("cog.valid").tolist() == [1.0, 0.0, 0.0]
    assert result.column("cog.cog_x").tolist() == [pytest.approx(y["cog_x"], abs=1e-12)] * 3
    reasons = cog.metrics()["cog.invalid_reasons"]
    assert set(reasons) == {"right arm contact estimate not valid",
                            "left arm, contact #: force # N is not above min_force = # N "
                            "(no contact normal; drop the contact)"}


def test_thesis_l_rl_biases_the_arm_estimates_but_not_their_mean(fmu_file):
    """Table 3.1 puts the contact sections 0.6 m apart; the thesis' L_RL = 0.597 m makes RPg
    and LPg wrong by about (0.6 - 0.597)/2 along the object axis (see docs/cog_estimation.md)."""
    y = plant(fmu_file, mode=1.0, u=0.1)
    right = [y[f"R_pB_{c}"] for c in "xyz"] + [y[f"R_fB_{c}"] for c in "xyz"]
    left = [y[f"L_pB_{c}"] for c in "xyz"] + [y[f"L_fB_{c}"] for c in "xyz"]
    _, _, values = CogEstimator("cog", contact_distance=0.597).estimate(right, left)
    assert values[5] - y["cog_z"] == pytest.approx(-0.0015, abs=1e-9)   # by right, z
    assert values[8] - y["cog_z"] == pytest.approx(+0.0015, abs=1e-9)   # by left, z
    assert values[2] == pytest.approx(y["cog_z"], abs=1e-12)           # their mean


def test_configuration_errors():
    with pytest.raises(ConfigError, match="contacts must be 1 or 2"):
        ContactEstimator("c", "right", contacts=3)
    with pytest.raises(ConfigError, match="'right' or 'left'"):
        ContactEstimator("c", "middle")
    with pytest.raises(ConfigError, match="not be parallel"):
        ContactEstimator("c", "left", contacts=2, reference=[0.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match="nominal_angles needs 5"):
        ContactEstimator("c", "left", contacts=2, nominal_angles=[60.0, 80.0])
    with pytest.raises(ConfigError, match="component 'cog'"):
        CogEstimator("cog", object_length=0.5, contact_distance=0.6)


def test_kinematic_model_reproduces_table_3_postures():
    # posture (1): H 0.325 m in front of the shoulder; posture (2): the forearm 60 deg above level
    for side, z in (("right", -0.3), ("left", 0.3)):
        kin = ArmKinematics(side)
        r_oh, p_oh = kin.flexion_in_origin([math.radians(a) for a in THESIS_POSTURES[1][side]])
        assert p_oh == pytest.approx([0.325, 0.0, z], abs=1e-15)
        assert kin.sign * r_oh[:, 2] == pytest.approx([1.0, 0.0, 0.0], abs=1e-15)
        r_oh, p_oh = kin.flexion_in_origin([math.radians(a) for a in THESIS_POSTURES[2][side]])
        assert kin.sign * r_oh[:, 2] == pytest.approx([0.5, -math.sqrt(3) / 2, 0.0], abs=1e-15)
