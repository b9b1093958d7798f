"""Chapter 5 cable model: A(q) against the CableArm FMU, routing checks, FMU behaviour."""

import ctypes
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy import extract, instantiate_fmu, read_model_description
from scipy.optimize import linprog

from hfcosim.fmu import build as fmubuild
from hfcosim.control.cable_pvfc import CablePVFCController, cable_setup_from_config
from hfcosim.config import validate_table
from hfcosim.errors import ConfigError
from hfcosim.models import TwoLinkArm
from hfcosim.models.cables import DEFAULT_ROUTING, CableArm, CableRouting, circle_path

from conftest import open_fmu

rng = np.random.default_rng(5)
ARM = TwoLinkArm(m1=0.5, m2=0.5, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=0.5 / 12, I2=0.5 / 12)


def random_routing(n=6):
    rows = []
    for _ in range(n):
        a, b = sorted(rng.choice(3, 2, replace=False))
        rows.append([int(a), *rng.uniform(-0.6, 0.6, 2), int(b), *rng.uniform(-0.3, 0.9, 2)])
    return CableRouting.from_rows(rows)


@pytest.fixture(scope="module")
def cable_fmu(tmp_path_factory):
    path = fmubuild.fmu_path("CableArm")
    folder = extract(str(path), tmp_path_factory.mktemp("cablearm"))
    return folder, read_model_description(folder)


def open_cable_arm(cable_fmu, fmi_type="ModelExchange", values=None):
    folder, md = cable_fmu
    return open_fmu(folder, md, fmi_type, values)


def arm_values(routing, **extra):
    values = {k: getattr(ARM, k) for k in ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2")}
    values.update(routing.fmu_parameters())
    values.update(extra)
    return values


def set_state(fmu, q, qd=(0.0, 0.0), Ta=(0.0,) * 6):
    x = (ctypes.c_double * 10)(*q, *qd, *Ta)
    fmu.setContinuousStates(x, 10)


# ---------------------------------------------------------------- A(q) against the FMU

@pytest.mark.parametrize("trial", range(4))
def test_structure_matrix_is_minus_length_gradient_of_the_fmu(cable_fmu, trial):
    """A = -(dl/dq)^T with l from the FMU's outputs (central differences), to 1e-6."""
    routing = DEFAULT_ROUTING if trial == 0 else random_routing()
    model = CableArm(ARM, routing)
    fmu, refs = open_cable_arm(cable_fmu, values=arm_values(routing, q2_0=1.0))
    lengths = [refs[f"l{i}"] for i in range(1, 7)]
    eps = 1e-6
    for q in rng.uniform([-1.0, 0.3], [0.5, 2.6], (5, 2)):
        set_state(fmu, q)
        np.testing.assert_allclose(fmu.getReal(lengths), model.lengths(q), rtol=0, atol=1e-12)
        dl = np.empty((6, 2))
        for j in range(2):
            e = np.eye(2)[j] * eps
            set_state(fmu, q + e)
            plus = np.array(fmu.getReal(lengths))
            set_state(fmu, q - e)
            minus = np.array(fmu.getReal(lengths))
            dl[:, j] = (plus - minus) / (2 * eps)
        np.testing.assert_allclose(model.structure_matrix(q), -dl.T, atol=1e-6)
    fmu.terminate()
    fmu.freeInstance()


def test_fmu_accelerations_are_the_arm_driven_by_A_T(cable_fmu):
    """der(qd) of the FMU = forward dynamics of tau = A(q) max(T, 0) + J^T f."""
    model = CableArm(ARM, DEFAULT_ROUTING)
    fmu, refs = open_cable_arm(cable_fmu, values=arm_values(DEFAULT_ROUTING, q2_0=1.0))
    for _ in range(5):
        q, qd = rng.uniform([-1, 0.3], [0.5, 2.6]), rng.uniform(-1, 1, 2)
        T, f = rng.uniform(-1.0, 5.0, 6), rng.uniform(-2, 2, 2)
        fmu.setReal([refs[f"T{i}"] for i in range(1, 7)] + [refs["fx"], refs["fy"]], [*T, *f])
        set_state(fmu, q, qd)
        der = (ctypes.c_double * 10)()
        fmu.getDerivatives(der, 10)
        tau = model.structure_matrix(q) @ np.maximum(T, 0.0)
        np.testing.assert_allclose(list(der)[2:4], ARM.forward_dynamics(q, qd, tau, f),
                                   rtol=1e-10, atol=1e-10)
        assert list(der)[4:] == [0.0] * 6  # no lag: the tension states do not move
    fmu.terminate()
    fmu.freeInstance()


def test_tension_lag_is_first_order_and_cables_never_push(cable_fmu):
    lag = 0.02
    values = arm_values(DEFAULT_ROUTING, q2_0=1.0, tension_0=1.0,
                        **{f"lag{i}": lag for i in range(1, 7)})
    values["integrator_step"] = 1e-4
    fmu, refs = open_cable_arm(cable_fmu, "CoSimulation", values)
    fmu.setReal([refs[f"T{i}"] for i in range(1, 7)], [3.0] * 6)
    fmu.doStep(0.0, 0.05)
    Ta = fmu.getReal([refs[f"Ta{i}"] for i in range(1, 7)])
    expected = 3.0 - 2.0 * math.exp(-0.05 / lag)
    np.testing.assert_allclose(Ta, expected, rtol=1e-8)
    fmu.terminate()
    fmu.freeInstance()
    # an ideal cable commanded to push is slack: all tensions negative -> no motion
    fmu, refs = open_cable_arm(cable_fmu, "CoSimulation", arm_values(DEFAULT_ROUTING, q2_0=1.0))
    fmu.setReal([refs[f"T{i}"] for i in range(1, 7)], [-2.0] * 6)
    fmu.doStep(0.0, 0.1)
    assert fmu.getReal([refs["qd1"], refs["qd2"]]) == [0.0, 0.0]
    fmu.terminate()
    fmu.freeInstance()


def test_fmu_rejects_bad_routing_bodies(cable_fmu):
    messages = []
    folder, md = cable_fmu
    fmu = instantiate_fmu(folder, md, "CoSimulation",
                          logger=lambda *a: messages.append(a[-1].decode()))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([refs["cable3_from_body"]], [2.0])  # 2 -> 2: a cable on one body
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    assert any("cable3_from_body" in m for m in messages)
    fmu.freeInstance()


def test_model_structure_dependencies_are_real(cable_fmu):
    """Every dependency the FMU really has is declared, and with a generic routing (all
    cables bi-articular) and mixed lags every declared one is real, except the switch-like
    ones (body indices, lag > 0 vs 0) that a small perturbation cannot reveal."""
    folder, md = cable_fmu
    rows = [[0, *rng.uniform(-0.5, 0.5, 2), 2, *rng.uniform(-0.2, 0.8, 2)] for _ in range(6)]
    routing = CableRouting.from_rows(rows)
    lags = {f"lag{i}": (0.05 if i <= 3 else 0.0) for i in range(1, 7)}
    values = arm_values(routing, gravity=9.81, damping=0.2, q1_0=0.3, q2_0=0.9, qd1_0=0.4,
                        qd2_0=-0.6, tension_0=1.5, **lags)
    fmu, refs = open_cable_arm(cable_fmu, values=values)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    inp = {k: 0.7 + 0.1 * i for i, k in enumerate(inputs)}
    fmu.setReal([refs[k] for k in inputs], list(inp.values()))
    states = [d.variable.derivative.name for d in md.derivatives]
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    declared.update({u.variable.name: {d.name for d in u.dependencies} for u in md.derivatives})
    base_state = [0.3, 0.9, 0.4, -0.6] + [1.5 + 0.1 * i for i in range(6)]
    state = (ctypes.c_double * 10)()

    def evaluate(s):
        state[:] = s
        fmu.setContinuousStates(state, 10)
        der = (ctypes.c_double * 10)()
        fmu.getDerivatives(der, 10)
        out = dict(zip([u.variable.name for u in md.outputs],
                       fmu.getReal([refs[u.variable.name] for u in md.outputs])))
        out.update(zip([u.variable.name for u in md.derivatives], list(der)))
        return out

    base = evaluate(base_state)
    found = {k: set() for k in base}
    for i, name in enumerate(states):
        s = list(base_state)
        s[i] += 1e-6
        for k, v in evaluate(s).items():
            if v != base[k]:
                found[k].add(name)
    for name in inputs:
        fmu.setReal([refs[name]], [inp[name] + 1e-6])
        for k, v in evaluate(base_state).items():
            if v != base[k]:
                found[k].add(name)
        fmu.setReal([refs[name]], [inp[name]])
    fmu.terminate()
    fmu.freeInstance()
    for k in declared:
        assert found[k] <= declared[k], k
    # ideal cables 4-6 act through T4..T6, lagged 1-3 through Ta1..Ta3
    switch = {"T1", "T2", "T3", "Ta4", "Ta5", "Ta6"}
    for k in ("der(qd1)", "der(qd2)"):
        assert declared[k] - found[k] == switch, k
    for k in declared:
        if k not in ("der(qd1)", "der(qd2)") and not k.startswith("der(Ta"):
            assert found[k] == declared[k], k


# ---------------------------------------------------------------- routing checks

@pytest.mark.parametrize("trial", range(10))
def test_analytic_structure_matrix_matches_finite_differences(trial):
    model = CableArm(ARM, random_routing())
    q = rng.uniform(-np.pi, np.pi, 2)
    eps = 1e-6
    dl = np.column_stack([(model.lengths(q + e) - model.lengths(q - e)) / (2 * eps)
                          for e in np.eye(2) * eps])
    np.testing.assert_allclose(model.structure_matrix(q), -dl.T, atol=1e-8)


def test_mono_articular_cables_act_on_one_joint():
    A = CableArm(ARM, DEFAULT_ROUTING).structure_matrix([0.2, 1.1])
    kinds = [c.kind for c in DEFAULT_ROUTING]
    for i, kind in enumerate(kinds):
        if kind == "shoulder":
            assert abs(A[1, i]) < 1e-12 and abs(A[0, i]) > 0.05
        elif kind == "elbow":
            assert abs(A[0, i]) < 1e-12 and abs(A[1, i]) > 0.05
        else:
            assert abs(A[0, i]) > 0.05 and abs(A[1, i]) > 0.05
    assert sorted(kinds) == ["biarticular"] * 2 + ["elbow"] * 2 + ["shoulder"] * 2


def lp_positive_null_margin(A):
    """Independent reference: max s s.t. A T = 0, T_i >= s, sum T = 1 (HiGHS)."""
    n = A.shape[1]
    c = np.r_[np.zeros(n), -1.0]
    A_eq = np.vstack([np.c_[A, np.zeros(2)], np.r_[np.ones(n), 0.0]])
    A_ub = np.c_[-np.eye(n), np.ones(n)]
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(n), A_eq=A_eq, b_eq=[0, 0, 1],
                  bounds=[(None, None)] * (n + 1), method="highs")
    return -res.fun


@pytest.mark.parametrize("trial", range(40))
def test_spanning_gap_agrees_with_linear_programming(trial):
    A = rng.normal(size=(2, 6))
    if trial % 2:
        A[:, :4] = np.abs(A[:, :4]) * np.sign(A[:, [4]])  # often all in one half-plane
    has_positive = lp_positive_null_margin(A) > 1e-9
    assert (CableArm.spanning_gap(A) < math.pi) == has_positive


def test_default_routing_is_usable_on_the_whole_task_circle():
    path = circle_path(ARM, (0.8, 0.8), 0.5, 720)
    report = CableArm(ARM, DEFAULT_ROUTING).check_path(path)
    assert report["ok"], report
    assert report["min_singular_value_m"] > 0.2
    assert report["min_spanning_margin_rad"] > 1.0
    for q in path[::60]:
        assert lp_positive_null_margin(CableArm(ARM, DEFAULT_ROUTING).structure_matrix(q)) > 0.02


def controller_table(**changes):
    cfg = {"E_bar": 2.0, "tension_min": [0.0], "tension_max": [5.0],
           "routing": DEFAULT_ROUTING.rows(),
           "model": {"m1": 0.5, "m2": 0.5, "I1": 0.5 / 12, "I2": 0.5 / 12}}
    cfg.update(changes)
    return validate_table(cfg, CablePVFCController.config_schema, "components.ctrl", "x.toml")


@pytest.mark.parametrize("rows, reason", [
    # every cable ends on link 1: no torque on joint 2, A(q) has rank 1 everywhere
    ([[0, -0.15, 0.45, 1, 0.45, 0.0], [0, -0.15, -0.45, 1, 0.45, 0.0],
      [0, 0.3, 0.5, 1, 0.6, 0.0], [0, 0.3, -0.5, 1, 0.6, 0.0],
      [0, 0.0, 0.3, 1, 0.3, 0.0], [0, 0.0, -0.3, 1, 0.3, 0.0]], "loses rank"),
    # only flexors: every cable turns the joints the same way, no positive null vector
    ([[0, -0.15, 0.45, 1, 0.45, 0.0], [0, -0.1, 0.4, 1, 0.5, 0.0],
      [1, 0.55, 0.2, 2, 0.35, 0.0], [1, 0.5, 0.25, 2, 0.3, 0.0],
      [0, 0.35, 0.45, 2, 0.45, 0.0], [0, 0.3, 0.5, 2, 0.4, 0.0]], "no strictly positive"),
])
def test_unusable_routing_is_a_config_error_naming_key_and_configuration(rows, reason):
    with pytest.raises(ConfigError) as info:
        CablePVFCController.check_config("ctrl", controller_table(routing=rows), "x.toml", ".")
    message = str(info.value)
    assert info.value.key == "components.ctrl.routing"
    assert reason in message and "at q = (" in message and "end effector" in message


def test_routing_rows_are_checked():
    with pytest.raises(ConfigError) as info:
        cable_setup_from_config(controller_table(routing=[[0, 0, 0, 0, 1, 1]] * 6),
                                "components.ctrl", "x.toml")
    assert info.value.key == "components.ctrl.routing[0]"
