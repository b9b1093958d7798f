"""DualArmHold FMU (thesis chapter 3 plant): model description, geometry, static equilibrium.

References used here are independent of the C code: hand-computed positions of the
Table 3.1/3.2 postures, the Python kinematic model of the estimators
(:class:`hfcosim.estimation.components.ArmKinematics`, written separately), and the
equilibrium of the object (sum of forces and moments on it).
"""

import math
import re

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from hfcosim.fmu import build as fmubuild
from hfcosim.estimation.components import ArmKinematics

from conftest import open_fmu

M, G, R_OBJ, R_ARM = 3.8, 9.8, 0.0825, 0.05
#: Generic values (no zero, no symmetry) so that every structural dependency shows.
GENERIC = dict(u=0.17, arm_radius=0.045, object_radius=0.09, object_length=1.3, object_mass=3.1, gravity=9.7,
               cog_offset=0.031, l_OA=0.21, l_AB=0.12, l_BD=0.09, l_DS=0.105, l_SE=0.05, l_EH=0.075,
               sensor_roll=0.3, dq_shoulder=0.05, dq_elbow=-0.04)


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    path = fmubuild.fmu_path("DualArmHold")
    folder = extract(str(path), tmp_path_factory.mktemp("dual"))
    return path, folder, read_model_description(folder)


class Log:
    def __init__(self):
        self.messages = []

    def __call__(self, env, name, status, category, message):
        self.messages.append(message.decode())


def open_arms(unpacked, values=None, kind="CoSimulation", logger=None, initialize=True):
    _, folder, md = unpacked
    return open_fmu(folder, md, kind, values, logger, initialize)


def outputs(unpacked, **values):
    """All outputs by name after initialisation with ``values``."""
    fmu, refs = open_arms(unpacked, values)
    names = [v.name for v in unpacked[2].modelVariables if v.causality == "output"]
    y = dict(zip(names, fmu.getReal([refs[n] for n in names])))
    fmu.terminate()
    fmu.freeInstance()
    return y


def vec(y, prefix):
    return np.array([y[f"{prefix}{c}"] for c in "xyz"])


# ---------------------------------------------------------------- model description


def test_validates_and_value_references_match_config_h(unpacked):
    path, _, md = unpacked
    assert validate_fmu(str(path)) == []
    config = (fmubuild.source_root() / "DualArmHold" / "config.h").read_text()
    body = re.sub(r"/\*.*?\*/", "", re.search(r"typedef enum \{([^{}]*)\} ValueReference;", config).group(1),
                  flags=re.S)
    enum = [item.strip() for item in body.split(",") if item.strip()]
    assert enum[:-1] == ["vr_" + v.name for v in md.modelVariables] and enum[-1] == "NUMBER_OF_VARIABLES"
    assert [v.valueReference for v in md.modelVariables] == list(range(len(md.modelVariables)))
    kinds = [v.causality for v in md.modelVariables]
    first_input = enum.index(re.search(r"#define VR_FIRST_INPUT (\w+)", config).group(1))
    first_output = enum.index(re.search(r"#define VR_FIRST_CALCULATED (\w+)", config).group(1))
    assert set(kinds[:first_input]) == {"parameter"} and set(kinds[first_input:first_output]) == {"input"}
    assert set(kinds[first_output:]) == {"output"}
    fmu, refs = open_arms(unpacked, initialize=False)
    fmu.enterInitializationMode()
    for v in md.modelVariables:
        if v.start is not None:
            assert fmu.getReal([refs[v.name]])[0] == float(v.start), v.name
    fmu.freeInstance()


def changed(before, after):
    return {n for n in before if before[n] != after[n]}


def test_model_structure_lists_exactly_the_real_dependencies(unpacked):
    """Perturb every input and parameter: declared dependencies == those that change a value.

    The model has two modes with different structure (u only matters in mode 1, the
    contact A only in mode 2), so the observed dependencies are the union over both.
    """
    md = unpacked[2]
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    params = [v.name for v in md.modelVariables if v.causality == "parameter" and v.name != "mode"]
    declared_out = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    declared_init = {u.variable.name: {d.name for d in u.dependencies} - {"mode"} for u in md.initialUnknowns}
    found_out = {n: set() for n in declared_out}
    found_init = {n: set() for n in declared_init}
    for mode in (1.0, 2.0):
        base_values = {**GENERIC, "mode": mode}
        fmu, refs = open_arms(unpacked, base_values)
        names = list(declared_out)

        def read():
            return dict(zip(names, fmu.getReal([refs[n] for n in names])))

        base = read()
        for known in inputs:
            fmu.setReal([refs[known]], [GENERIC[known] + 1e-6])
            for unknown in changed(base, read()):
                found_out[unknown].add(known)
            fmu.setReal([refs[known]], [GENERIC[known]])
        fmu.freeInstance()
        base = outputs(unpacked, **base_values)
        for known in params + inputs:
            perturbed = {**base_values, known: GENERIC[known] * (1 + 1e-6) + 1e-7}
            for unknown in changed(base, outputs(unpacked, **perturbed)):
                found_init[unknown].add(known)
    assert found_out == declared_out
    assert found_init == declared_init


# ---------------------------------------------------------------- geometry (Tables 3.1, 3.2)


@pytest.mark.parametrize("u", [0.10, 0.25])
def test_posture_1_places_the_contacts_and_cog_as_computed_by_hand(unpacked, u):
    # Straight arms held level forward: H is l_BD + l_DS + l_SE + l_EH = 0.325 m in front of
    # the shoulder, at z = -/+ (0.2 + 0.1); the object lies on top (y is down).
    y = outputs(unpacked, mode=1.0, u=u, cog_offset=0.05)
    for side, z in (("R", -0.3), ("L", 0.3)):
        assert vec(y, f"{side}_pB_") == pytest.approx([0.325 + u, -R_ARM, z], abs=1e-15)
        assert vec(y, f"{side}_pA_") == pytest.approx([0.0, 0.0, 0.0], abs=0)
    assert vec(y, "cog_") == pytest.approx([0.325 + u, -(R_ARM + R_OBJ), 0.05], abs=1e-15)
    assert y["contact_separation"] == pytest.approx(0.6, abs=1e-15)
    # lever rule (3.1.35): L_R = 0.35, L_L = 0.25
    assert y["R_load"] == pytest.approx(M * G * 0.25 / 0.6, rel=1e-14)
    assert y["L_load"] == pytest.approx(M * G * 0.35 / 0.6, rel=1e-14)
    assert vec(y, "R_fB_") == pytest.approx([0.0, y["R_load"], 0.0], abs=1e-13)
    # sensor frame: x_S up, z_S forward along the arm; the load is 0.115 + u in front of S
    sensor = [y[f"R_{k}"] for k in ("fx", "fy", "fz", "mx", "mz")]
    assert sensor == pytest.approx([-y["R_load"], 0, 0, 0, 0], abs=1e-13)
    assert y["R_my"] == pytest.approx((0.115 + u) * y["R_load"], rel=1e-13)
    assert [math.degrees(y[f"R_q{j}"]) for j in "ABDEH"] == pytest.approx([90, -80, 0, 0, 0])
    assert [math.degrees(y[f"L_q{j}"]) for j in "ABDEH"] == pytest.approx([90, 80, 0, 0, 0])


def test_posture_2_cradles_the_object_with_normals_at_30_and_60_degrees(unpacked):
    y = outputs(unpacked, mode=2.0, cog_offset=0.05)
    down = np.array([0.0, 1.0, 0.0])
    for side, load in (("R", y["R_load"]), ("L", y["L_load"])):
        fa, fb = vec(y, f"{side}_fA_"), vec(y, f"{side}_fB_")
        # force on the arm along I_OA / I_OB, at theta1 = 30 deg / theta2 = 60 deg from the
        # vertical on either side (Fig. 3.6); the weight share splits sqrt(3)/2 : 1/2
        assert math.degrees(math.acos(fa @ down / np.linalg.norm(fa))) == pytest.approx(30.0, abs=1e-9)
        assert math.degrees(math.acos(fb @ down / np.linalg.norm(fb))) == pytest.approx(60.0, abs=1e-9)
        assert np.sign(fa[0]) == -1 and np.sign(fb[0]) == 1  # A behind, B in front
        assert np.linalg.norm(fa) == pytest.approx(math.sqrt(3) / 2 * load, rel=1e-12)
        assert np.linalg.norm(fb) == pytest.approx(0.5 * load, rel=1e-12)
        # both contacts 0.1325 m = R + r from the elbow corner H, on one object cross-section
        pa, pb = vec(y, f"{side}_pA_"), vec(y, f"{side}_pB_")
        assert pa[2] == pb[2] == pytest.approx(0.3 if side == "L" else -0.3, abs=1e-15)
        centre_a = pa - R_OBJ * fa / np.linalg.norm(fa)
        centre_b = pb - R_OBJ * fb / np.linalg.norm(fb)
        assert centre_a == pytest.approx(centre_b, abs=1e-15)
        assert centre_a[:2] == pytest.approx(vec(y, "cog_")[:2], abs=1e-15)


@pytest.mark.parametrize("mode, values", [
    (1.0, dict(u=0.25)), (2.0, {}), (2.0, dict(dq_shoulder=0.3, sensor_roll=0.4)),
    (1.0, dict(u=0.1, dq_shoulder=0.2, dq_elbow=-0.2, cog_offset=-0.07)),
])
def test_python_kinematic_model_agrees_with_the_fmu(unpacked, mode, values):
    """The estimators' ArmKinematics (independent Python code) reproduces the FMU's chain:
    the sensor wrench recomputed from the FMU's contact outputs equals the FMU's output."""
    y = outputs(unpacked, mode=mode, **values)
    for side, s in (("right", "R"), ("left", "L")):
        kin = ArmKinematics(side, sensor_roll=values.get("sensor_roll", 0.0))
        q = [y[f"{s}_q{j}"] for j in "ABDEH"]
        r_os, p_os = kin.frames(q)["S"]
        force, moment = np.zeros(3), np.zeros(3)
        for k in ("A", "B"):
            f = vec(y, f"{s}_f{k}_")
            force += f
            moment += np.cross(vec(y, f"{s}_p{k}_") - p_os, f)
        assert [y[f"{s}_{c}"] for c in ("fx", "fy", "fz")] == pytest.approx(r_os.T @ force, abs=1e-12)
        assert [y[f"{s}_{c}"] for c in ("mx", "my", "mz")] == pytest.approx(r_os.T @ moment, abs=1e-12)
        r_oh, p_oh = kin.flexion_in_origin(q)
        pb_h = r_oh.T @ (vec(y, f"{s}_pB_") - p_oh)
        assert math.hypot(pb_h[0], pb_h[1]) == pytest.approx(R_ARM, abs=1e-14)  # on the forearm cylinder
        if mode == 1.0:
            assert abs(pb_h[2]) == pytest.approx(values["u"], abs=1e-14)


@pytest.mark.parametrize("mode, values", [
    (1.0, dict(u=0.1)), (1.0, dict(u=0.25, cog_offset=-0.1)), (2.0, dict(cog_offset=0.05)),
    (2.0, dict(cog_offset=0.02, dq_shoulder=0.25)), (2.0, dict(dq_shoulder=-0.4, dq_elbow=0.2)),
    (1.0, dict(dq_shoulder=0.3, dq_elbow=-0.3)),
])
def test_the_object_is_in_static_equilibrium(unpacked, mode, values):
    """Forces of the arms on the object (-F_j) balance the weight, and their moments about
    the CoG vanish; the mirror-symmetric arms carry the lever-rule shares."""
    y = outputs(unpacked, mode=mode, **values)
    cog = vec(y, "cog_")
    force, moment = np.array([0.0, M * G, 0.0]), np.zeros(3)
    for s in "RL":
        for k in ("A", "B"):
            f = -vec(y, f"{s}_f{k}_")
            force += f
            moment += np.cross(vec(y, f"{s}_p{k}_") - cog, f)
    assert y["equilibrium_residual"] == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(force) == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(moment) == pytest.approx(0.0, abs=1e-12)
    # contact points lie on the object surface: distance R from its axis (lateral line through G)
    for s in "RL":
        for k in ("A", "B") if mode == 2.0 else ("B",):
            d = vec(y, f"{s}_p{k}_") - cog
            assert math.hypot(d[0], d[1]) == pytest.approx(R_OBJ, abs=1e-14)


def test_a_tilted_forearm_cannot_hold_the_object_and_says_so(unpacked):
    # one contact per arm, forearm pitched by 0.2 rad: the object would roll; the normal
    # force carries W cos(0.2) and W sin(0.2) per arm is unbalanced
    y = outputs(unpacked, mode=1.0, dq_shoulder=0.2)
    assert y["equilibrium_residual"] == pytest.approx(M * G * math.sin(0.2), rel=1e-12)
    assert np.linalg.norm(vec(y, "R_fB_")) == pytest.approx(y["R_load"] * math.cos(0.2), rel=1e-12)


def test_model_exchange_gives_the_same_outputs(unpacked):
    values = dict(mode=2.0, cog_offset=0.03, dq_shoulder=0.1)
    cs = outputs(unpacked, **values)
    fmu, refs = open_arms(unpacked, values, kind="ModelExchange")
    me = dict(zip(cs, fmu.getReal([refs[n] for n in cs])))
    fmu.freeInstance()
    assert me == cs


@pytest.mark.parametrize("values, reason", [
    (dict(mode=3.0), "mode must be 1"),
    (dict(cog_offset=0.25), "both contact sections"),
    (dict(object_radius=0.0), "must be > 0 m"),
    (dict(u=-0.1), "must be >= 0"),
])
def test_invalid_parameters_fail_initialisation_with_a_reason(unpacked, values, reason):
    log = Log()
    fmu, _ = open_arms(unpacked, values, logger=log, initialize=False)
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    assert any(reason in m for m in log.messages), log.messages


def test_an_elbow_that_cannot_cradle_the_object_is_an_error(unpacked):
    log = Log()
    fmu, refs = open_arms(unpacked, dict(mode=2.0), logger=log)
    fmu.setReal([refs["dq_elbow"]], [1.2])  # interior angle 90 + 69 deg > 150 deg
    with pytest.raises(FMICallException):
        fmu.getReal([refs["cog_x"]])
    fmu.freeInstance()
    assert any("interior elbow angle" in m and "150" in m for m in log.messages), log.messages
