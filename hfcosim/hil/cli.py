"""The HIL subcommands of ``hfcosim``: ``hfcosim hil``, ``hfcosim emulate``, ``hfcosim control``.

:func:`add_parsers` adds them to the one ``hfcosim`` parser (:func:`hfcosim.cli.main`
calls it); ``python -m hfcosim.hil hil|emulate|control ...`` is the same ``main``.  This
module imports nothing of :mod:`hfcosim.cli`.

Exit status as for ``hfcosim run``: 0 complete; 1 the run failed; 2 bad input (one line
on stderr); 130 interrupted (results so far are in the run folder, marked partial).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any

from ..progress import Progress

__all__ = ["add_parsers"]


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    bus = {}
    if getattr(args, "interface", None):
        bus["interface"] = args.interface
    if getattr(args, "channel", None):
        bus["channel"] = args.channel
    elif bus.get("interface") == "socketcan":
        # the config's channel names a virtual or remote bus; SocketCAN's is a network device
        bus["channel"] = "vcan0"
    out = {"hal": {"bus": bus}} if bus else {}
    if getattr(args, "no_faults", False):
        out["faults"] = {"enabled": False}
    if getattr(args, "faults", False):
        out["faults"] = {"enabled": True}
    if getattr(args, "log", None):
        out.setdefault("hil", {})["log"] = args.log
    return out


def _fmt(value: Any, spec: str) -> str:
    try:
        return format(value, spec)
    except (TypeError, ValueError):
        return str(value)


def _report(outcome: Any, label: str) -> int:
    m = outcome.metrics
    print(f"run folder: {outcome.outdir}")
    rate = m.get("hil_cycles_per_s")
    if rate is None and m.get("wall_time_s") and m.get("steps") is not None:
        rate = (m["steps"] + 1) / m["wall_time_s"]
    rate_text = f"  ({rate:.0f} cycles/s)" if isinstance(rate, (int, float)) else ""
    print(f"{label}: status {outcome.status}  cycles {m.get('hil_cycles', m.get('steps'))}{rate_text}")
    if "frames_sent" in m:
        print(f"  frames sent {m.get('frames_sent')}  received {m.get('frames_received')}  bus load "
              f"{_fmt(m.get('bus_load_percent'), '.1f')} % worst case, "
              f"{_fmt(m.get('bus_load_measured_percent'), '.1f')} % measured  log {m.get('can_log')}")
    if "latency_p50_us" in m:
        misses = (f"  deadline misses {m.get('deadline_misses')} (deadline {_fmt(m.get('deadline_us'), '.0f')} us)"
                  if m.get("deadline_misses") is not None else "")
        print(f"  cycle latency p50 {_fmt(m.get('latency_p50_us'), '.0f')} us  p99 "
              f"{_fmt(m.get('latency_p99_us'), '.0f')} us  max {_fmt(m.get('latency_max_us'), '.0f')} us{misses}")
    from .effort import summary_lines  # noqa: PLC0415
    effort = summary_lines(m)
    if effort:
        print("  actuator effort (command before clamping) and HIL claims against the direct run:")
        for line in effort:
            print(line)
    if m.get("hil_role") == "emulate" and m.get("faults"):
        print(f"  faults injected {m.get('faults_injected')} of {len(m['faults'])} "
              f"(detection is reported by the control process)")
        for row in m["faults"]:
            if row["injected"]:
                print(f"    {row['kind']:<9} {row['device']:<8} cycles {row['first_injection_cycle']}"
                      f"..{row['last_injection_cycle']}")
    elif m.get("faults_configured") or m.get("faults_injected"):
        print(f"  faults injected {m.get('faults_injected')}  detected {m.get('faults_detected')}  "
              f"safe state entered: {m.get('safe_state_entered')}")
        for row in m.get("faults", []):
            if "detected_cycle" in row:
                state = "safe" if row.get("safe_state_at_detection") else "not safe"
                print(f"    {row['kind']:<9} {row['device']:<8} injected cycle "
                      f"{row.get('first_injection_cycle')}"
                      f"  detected cycle {row['detected_cycle']} as {row['detected_as']} "
                      f"(+{row['detection_latency_cycles']}, bound {row['detection_bound_cycles']})  {state}")
            elif row.get("injected"):
                print(f"    {row['kind']:<9} {row['device']:<8} injected cycle "
                      f"{row.get('first_injection_cycle')}  NOT DETECTED")
    if m.get("hil_left_out"):
        print(f"  left out (they need both processes' signals): {', '.join(m['hil_left_out'])}")
    if outcome.status == "interrupted":
        print("interrupted: results so far are in the run folder, marked partial", file=sys.stderr)
        return 130
    if outcome.status == "failed":
        print(f"hfcosim: run failed: {outcome.error}", file=sys.stderr)
        return 1
    return 0


def _done(progress: Progress | None, outcome: Any) -> None:
    """End the progress line: at 100 % when the run completed (the master reports at intervals)."""
    if progress is None:
        return
    t_end = outcome.metrics.get("simulated_time_s")
    if outcome.status == "complete" and isinstance(t_end, (int, float)):
        progress(1.0, float(t_end))
    progress.done()


def _warnings_as_lines() -> None:
    """Show warnings (bus load above 70 %, ...) as one line on stderr."""
    def show(message: Warning | str, category: type, filename: str, lineno: int, file: Any = None,
             line: str | None = None) -> None:
        print(f"hfcosim: warning: {message}", file=sys.stderr)
    warnings.showwarning = show


def _cmd_hil(args: argparse.Namespace) -> int:
    _warnings_as_lines()
    # the runner (fmpy, python-can, the experiments) loads when a command runs, as every
    # command of hfcosim.cli does: `hfcosim --help` stays fast
    from .runner import run_hil  # noqa: PLC0415
    progress = None if args.quiet else Progress("hil")
    outcome = run_hil(args.config, mode=args.mode, outdir=args.output, progress=progress,
                      plots=not args.no_plots, stop_time=args.stop_time, overrides=_overrides(args))
    _done(progress, outcome)
    return _report(outcome, f"hil ({outcome.metrics.get('hil_mode')})")


def _cmd_emulate(args: argparse.Namespace) -> int:
    _warnings_as_lines()
    # the runner (fmpy, python-can, the experiments) loads when a command runs, as every
    # command of hfcosim.cli does: `hfcosim --help` stays fast
    from .runner import run_emulate  # noqa: PLC0415
    progress = None if args.quiet else Progress("emulate")
    outcome = run_emulate(args.config, outdir=args.output, progress=progress, plots=not args.no_plots,
                          stop_time=args.stop_time, overrides=_overrides(args))
    _done(progress, outcome)
    return _report(outcome, "emulate")


def _cmd_control(args: argparse.Namespace) -> int:
    _warnings_as_lines()
    # the runner (fmpy, python-can, the experiments) loads when a command runs, as every
    # command of hfcosim.cli does: `hfcosim --help` stays fast
    from .runner import run_control  # noqa: PLC0415
    progress = None if args.quiet else Progress("control")
    outcome = run_control(args.config, mode=args.mode, outdir=args.output, progress=progress,
                          plots=not args.no_plots, stop_time=args.stop_time, overrides=_overrides(args))
    _done(progress, outcome)
    return _report(outcome, f"control ({outcome.metrics.get('hil_mode')})")


def _common(p: argparse.ArgumentParser, bus: bool = True) -> None:
    p.add_argument("config", help="HIL config, e.g. configs/hil/pric_case4.toml")
    p.add_argument("-o", "--output", metavar="OUTDIR", help="run folder (default: runs/<name>-<timestamp>/)")
    p.add_argument("--stop-time", type=float, metavar="S", help="replace the scenario's stop time (s)")
    p.add_argument("--log", metavar="FILE", help="CAN log file name in the run folder (.asc or .blf)")
    faults = p.add_mutually_exclusive_group()
    faults.add_argument("--faults", action="store_true", help="enable the config's [faults] block")
    faults.add_argument("--no-faults", action="store_true", help="disable the config's [faults] block")
    if bus:
        p.add_argument("--interface", metavar="NAME",
                       help="CAN interface instead of the config's (socketcan, remote, virtual, ...)")
        p.add_argument("--channel", metavar="CH",
                       help="CAN channel (vcan0, can0, ws://localhost:54701/, ...)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def add_parsers(subparsers: Any) -> tuple[argparse.ArgumentParser, ...]:
    """Add the ``hil``, ``emulate`` and ``control`` commands to an argparse subparsers object."""
    hil = subparsers.add_parser(
        "hil", help="run a HIL config in one process (plant FMUs behind CAN device emulators)",
        description="Run the scenario of a HIL config with the controller talking to emulated CAN devices "
                    "(hal) that the plant FMUs drive. lockstep: SYNC -> sensor and feedback frames -> "
                    "controller -> command frames -> plant step, deterministic and as fast as possible; "
                    "realtime: paced by the wall clock at the control rate, recording the latency of every "
                    "cycle and the deadline misses. Writes the run folder of the direct scenario (same "
                    "results.csv columns) plus the CAN log, events.csv and hil_cycles.csv.")
    _common(hil)
    hil.add_argument("--mode", choices=("lockstep", "realtime"), help="default: the config's [hil] mode")
    hil.set_defaults(func=_cmd_hil)

    emu = subparsers.add_parser(
        "emulate", help="run the plant side of a HIL config: FMUs behind emulated devices on a shared bus",
        description="The plant process of a two-process HIL run: the plant FMUs behind the hal device "
                    "emulators, stepped once per SYNC of the host. Start it before `hfcosim control` on the "
                    "same socketcan or remote bus (python -m hal.bridge, 127.0.0.1 only).")
    _common(emu)
    emu.set_defaults(func=_cmd_emulate)

    ctl = subparsers.add_parser(
        "control", help="run the controller side of a HIL config against devices on a shared bus",
        description="The controller process of a two-process HIL run: the controller on hal's "
                    "HardwareInterface, against `hfcosim emulate` or real devices on socketcan/remote.")
    _common(ctl)
    ctl.add_argument("--mode", choices=("lockstep", "realtime"), help="default: the config's [hil] mode")
    ctl.set_defaults(func=_cmd_control)
    return hil, emu, ctl
