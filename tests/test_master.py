"""The co-simulation master: time grid, stepping order, wiring checks, interruption."""

import math

import numpy as np
import pytest

from hfcosim.cosim.component import Component
from hfcosim.cosim.master import Connection, System, parse_connection
from hfcosim.errors import ConfigError, WiringError


class Const(Component):
    stateful = False

    def __init__(self, name, value):
        super().__init__(name, [], ["y"], feedthrough=False)
        self.value = value

    def output(self, t):
        self.y[0] = self.value


class Clock(Component):
    stateful = False

    def __init__(self, name):
        super().__init__(name, [], ["t"], feedthrough=False)

    def output(self, t):
        self.y[0] = t


class Gain(Component):
    stateful = False

    def __init__(self, name, k):
        super().__init__(name, ["u"], ["y"])
        self.k = k

    def output(self, t):
        self.y[0] = self.k * float(self.u[0])


class Integrator(Component):
    """x' = u, explicit over the held input; output x (no direct feedthrough)."""

    def __init__(self, name, x0=0.0):
        super().__init__(name, ["u"], ["x"], feedthrough=False)
        self.x0 = x0

    def setup(self, t0, h):
        self.x = self.x0

    def output(self, t):
        self.y[0] = self.x

    def advance(self, t, h):
        self.x += h * self.u[0]


def c(text, **kw):
    conn = parse_connection(text)
    return Connection(conn.source, conn.target, **kw)


def test_time_is_t0_plus_k_h_not_accumulated():
    clock = Clock("clk")
    with System([clock], [], start_time=0.3, stop_time=1000.3, step=0.1) as sys_:
        res = sys_.run()
    k = np.arange(len(res.time))
    assert len(res.time) == 10001
    assert np.array_equal(res.time, 0.3 + k * 0.1)
    assert np.array_equal(res.column("clk.t"), res.time)
    # accumulating h would have drifted from the exact grid
    acc = np.cumsum(np.r_[0.3, np.full(10000, 0.1)])
    assert np.abs(acc - res.time).max() > 0


def test_zero_order_hold_and_gauss_seidel_order():
    """x_{k+1} = x_k - a h x_k exactly: the gain sees the integrator's output at t_k."""
    a, h = 2.0, 0.01
    integ, gain = Integrator("i", x0=1.0), Gain("g", -a)
    # list the consumer first: the master must still order the integrator before it
    with System([gain, integ], [c("i.x -> g.u"), c("g.y -> i.u")], 0.0, 1.0, h) as sys_:
        assert [x.name for x in sys_.order].index("i") < [x.name for x in sys_.order].index("g")
        res = sys_.run()
    expected = (1.0 - a * h) ** np.arange(len(res.time))
    np.testing.assert_allclose(res.column("i.x"), expected, rtol=1e-12)


def test_output_interval_records_every_nth_step():
    with System([Clock("clk")], [], 0.0, 1.0, 0.001, output_interval=0.01) as sys_:
        res = sys_.run()
    assert len(res.time) == 101
    np.testing.assert_allclose(res.time, np.arange(101) * 0.01, atol=1e-12)


def test_output_interval_must_be_multiple_of_step():
    with pytest.raises(ConfigError, match="multiple"):
        System([Clock("clk")], [], 0.0, 1.0, 0.001, output_interval=0.0015)


def test_unknown_component_is_named():
    with pytest.raises(WiringError, match="no component 'nope'"):
        System([Const("a", 1.0), Gain("g", 1.0)], [c("nope.y -> g.u")], 0, 1, 0.1)


def test_unknown_port_is_named():
    with pytest.raises(WiringError, match=r"'a' has no output 'z'.*outputs: y"):
        System([Const("a", 1.0), Gain("g", 1.0)], [c("a.z -> g.u")], 0, 1, 0.1)
    with pytest.raises(WiringError, match=r"'g' has no input 'v'"):
        System([Const("a", 1.0), Gain("g", 1.0)], [c("a.y -> g.v")], 0, 1, 0.1)


def test_input_wired_twice_is_named():
    comps = [Const("a", 1.0), Const("b", 2.0), Gain("g", 1.0)]
    with pytest.raises(WiringError, match=r"input g\.u is wired twice"):
        System(comps, [c("a.y -> g.u"), c("b.y -> g.u")], 0, 1, 0.1)


def test_unwired_input_is_named():
    with pytest.raises(WiringError, match=r"unwired input\(s\): g\.u"):
        System([Gain("g", 1.0)], [], 0, 1, 0.1)


def test_algebraic_loop_is_reported_with_its_ports():
    comps = [Gain("g1", 0.5), Gain("g2", 0.5)]
    with pytest.raises(WiringError, match=r"algebraic loop: g1\.y -> g2\.y -> g1\.y|"
                                          r"algebraic loop: g2\.y -> g1\.y -> g2\.y"):
        System(comps, [c("g1.y -> g2.u"), c("g2.y -> g1.u")], 0, 1, 0.1)


def test_loop_through_a_state_is_not_algebraic():
    comps = [Integrator("i"), Gain("g", -1.0)]
    System(comps, [c("i.x -> g.u"), c("g.y -> i.u")], 0, 1, 0.1).close()


def test_one_step_delay_breaks_the_loop_and_delays_by_one_step():
    clock, g1, g2 = Clock("clk"), Gain("g1", 1.0), Gain("g2", 1.0)
    # g2.u gets clk.t through a delay; loop g1 <-> g2 is broken by the delay on g1.u
    comps = [clock, g1, g2]
    conns = [c("clk.t -> g2.u", delay=1, initial=-7.0), c("g2.y -> g1.u")]
    with System(comps, conns, 0.0, 1.0, 0.1) as sys_:
        res = sys_.run()
    t = res.time
    assert res.column("g2.y")[0] == -7.0
    np.testing.assert_allclose(res.column("g2.y")[1:], t[:-1], atol=1e-15)
    # and a real loop is accepted once one edge is delayed
    loop = [c("g1.y -> g2.u"), c("g2.y -> g1.u", delay=1)]
    System([Gain("g1", 0.5), Gain("g2", 0.5)], loop, 0, 1, 0.1).close()


def test_interrupt_keeps_recorded_data_and_marks_partial():
    class Interrupt(Component):
        stateful = False

        def __init__(self):
            super().__init__("stop", [], ["y"], feedthrough=False)

        def output(self, t):
            if t >= 0.5 - 1e-12:
                raise KeyboardInterrupt
            self.y[0] = t

    with System([Interrupt()], [], 0.0, 1.0, 0.1) as sys_:
        res = sys_.run()
    assert res.status == "interrupted" and res.partial
    np.testing.assert_allclose(res.time, [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(res.column("stop.y"), res.time)


def test_divergence_is_reported_with_the_signal_name():
    integ, gain = Integrator("i", x0=1.0), Gain("g", 1e6)
    with System([integ, gain], [c("i.x -> g.u"), c("g.y -> i.u")], 0, 100, 0.01) as sys_:
        res = sys_.run()
    assert res.status == "failed"
    assert "i.x" in res.error and "non-finite" in res.error
    assert len(res.time) > 0 and all(math.isfinite(v) for v in res.column("i.x")[:10])


@pytest.mark.parametrize("text, match", [
    ("a.y => b.u", "must be written"),
    ("a -> b.u", "component.port"),
    ({"from": "a.y"}, "needs 'from' and 'to'"),
    ({"from": "a.y", "to": "b.u", "delay": 2}, "delay must be 0 or 1"),
    ({"from": "a.y", "to": "b.u", "lag": 1}, "unknown keys"),
])
def test_bad_connection_syntax(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_connection(text)


class _FreezeProbe(Component):
    """Records the garbage collector's frozen-object count at each output; fails at ``fail_at``."""

    stateful = False

    def __init__(self, name, fail_at=None):
        super().__init__(name, [], ["y"], feedthrough=False)
        self.fail_at, self.counts = fail_at, []

    def output(self, t):
        import gc
        self.counts.append(gc.get_freeze_count())
        if self.fail_at is not None and t >= self.fail_at:
            raise RuntimeError("probe failure")
        self.y[0] = t


@pytest.mark.parametrize("fail_at", [None, 0.05])
def test_the_loop_freezes_the_objects_made_before_it_and_unfreezes_them(fail_at):
    import gc
    assert gc.get_freeze_count() == 0
    probe = _FreezeProbe("p", fail_at)
    sys_ = System([probe], [], start_time=0.0, stop_time=0.1, step=0.01)
    result = sys_.run()
    assert result.status == ("failed" if fail_at else "complete")
    assert len(probe.counts) > 3 and min(probe.counts) > 1000   # (the interpreter's own objects)
    assert gc.get_freeze_count() == 0                           # unfrozen, also after a failure


def test_the_loop_leaves_a_freeze_it_did_not_make():
    import gc
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        System([_FreezeProbe("p")], [], start_time=0.0, stop_time=0.05, step=0.01).run()
        assert gc.get_freeze_count() == before
    finally:
        gc.unfreeze()
