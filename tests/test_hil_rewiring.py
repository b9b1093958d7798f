"""The rewiring of a scenario for HIL is a pure step: config in, plain config out, with a
declared cycle order; the bridges reach the session by its registered name."""

import copy
import types
from pathlib import Path

import pytest

from hfcosim.config import dump_toml
from hfcosim.cosim.builder import build_system
from hfcosim.hil import HILError, load_hil_config
from hfcosim.hil.rewire import cycle_order, hil_system_config
from hfcosim.hil.runner import prepare
from hfcosim.hil.session import lookup_session, registered

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "configs" / "hil" / "impedance_wall.toml"


@pytest.fixture(scope="module")
def planned():
    cfg = load_hil_config(HIL, stop_time=0.01)
    return cfg, prepare(cfg)


def _plain(value):
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (str, int, float, bool))


@pytest.mark.parametrize("role", ["hil", "control", "plant"])
def test_the_rewired_config_is_plain_data_and_the_same_every_time(planned, role):
    cfg, plan = planned
    before = copy.deepcopy(cfg.scenario)
    derived, left_out = hil_system_config(cfg, plan, role, "session-x")
    again, _ = hil_system_config(cfg, plan, role, "session-x")
    assert _plain(derived) and derived == again
    assert cfg.scenario == before                      # the input is not changed
    dump_toml({k: v for k, v in derived.items() if not k.startswith("_")})   # writable as TOML
    bridges = {n: t for n, t in derived["components"].items() if n.startswith("hil_")}
    assert bridges and all(t["session"] == "session-x" for t in bridges.values())
    sides = {"control": ({"ctrl", "hil_in", "hil_out"}, {"arm", "wall", "contact"}),
             "plant": ({"arm", "wall", "contact", "hil_plant"}, {"ctrl", "hil_in"}),
             "hil": ({"arm", "ctrl", "contact", "hil_in", "hil_out"}, {"hil_plant"})}
    present, absent = sides[role]
    assert present <= set(derived["components"]) and not absent & set(derived["components"])
    assert not left_out


def test_the_cycle_order_puts_the_bridges_around_the_controller(planned):
    cfg, plan = planned
    derived, _ = hil_system_config(cfg, plan, "hil", "s")
    names = list(derived["components"])
    assert names == cycle_order(cfg, [n for n in plan.order], "hil")
    assert names.index("ctrl") < names.index("hil_in") < names.index("hil_out") < names.index("contact")
    session = types.SimpleNamespace(role="hil", cfg=cfg, close=lambda: None)
    with registered(session) as name:
        derived, _ = hil_system_config(cfg, plan, "hil", name)
        with build_system(derived) as system:
            order = [c.name for c in system.order]
    # the master keeps it: SYNC and read, the controller, the commands, then the monitor
    assert order.index("hil_in") < order.index("ctrl") < order.index("hil_out") < order.index("contact")


def test_a_bridge_without_a_running_session_is_refused(planned):
    cfg, plan = planned
    derived, _ = hil_system_config(cfg, plan, "hil", "nobody")
    with pytest.raises(HILError, match="no HIL session 'nobody'"):
        build_system(derived)
    with pytest.raises(HILError):
        lookup_session("nobody")
