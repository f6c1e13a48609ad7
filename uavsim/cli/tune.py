"""``uavsim tune AIRFRAME``: linear loop design, gains file, nonlinear verification.

Steps: trim and linearise the bare airframe (:mod:`uavsim.tuning.linmodel`), print its flying
qualities (:mod:`uavsim.tuning.flying_qualities`), optimise the inner and outer loop gains to the
margin / overshoot targets (:mod:`uavsim.tuning.design`), write the gains file, then fly the
inner-loop steps and altitude / airspeed steps through the guidance autopilot on the nonlinear
JSBSim model (:mod:`uavsim.tuning.verify`) and print linear and nonlinear figures side by side
(nonlinear rise times must be within 25 % of the linear prediction).

Exit codes: 0 all targets and checks met; 1 a target or check missed (gains still written);
2 bad input (unknown airframe, no trim at the requested point).
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: Option defaults, kept here so that ``--help`` imports neither python-control nor JSBSim;
#: tests/test_cli.py checks them against :class:`uavsim.tuning.design.Targets` and friends.
GM_DB_DEFAULT = 6.0
PM_DEG_DEFAULT = 45.0
OVERSHOOT_PCT_DEFAULT = 15.0
CATEGORY_CHOICES = ("A", "B", "C")
GUIDANCE_DT_S_DEFAULT = 0.05


def register(subparsers) -> None:
    """Add the ``tune`` sub-command."""
    p = subparsers.add_parser(
        "tune",
        help="tune an airframe's autopilot gains (python-control) and check flying qualities",
        description="Trim and linearise the bare airframe, report its flying qualities, optimise "
        "the inner and outer loop gains to margin / overshoot targets, write the gains "
        "file and verify it on the nonlinear JSBSim model.",
    )
    p.add_argument("airframe", help="airframe type (a folder of aircraft/)")
    p.add_argument(
        "--alt", type=float, default=2000.0, metavar="M", help="trim height above ground [m] (default 2000)"
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="MPS",
        help="trim true airspeed [m/s] (default: the airframe's cruise speed)",
    )
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        metavar="PATH",
        help="gains file to write (default ./<airframe>_gains.toml in the current directory; the shipped aircraft/<airframe>/gains.toml is read as the template and never overwritten unless named here)",
    )
    p.add_argument("--no-verify", action="store_true", help="skip the nonlinear step checks")
    p.add_argument(
        "--band",
        action="store_true",
        help="also design for the ends of the airframe's cruise speed band at --alt "
        "(worst case of the three points; about three times slower)",
    )
    p.add_argument(
        "--envelope",
        action="store_true",
        help="gain-scheduled design over the whole envelope (speed band x 500/2000/4000 m x full / "
        "near-empty tanks): tune at every grid point, schedule on dynamic pressure, prove the "
        "margins at grid and mid points and in an uncertainty sweep, fly the corner steps on JSBSim",
    )
    p.add_argument(
        "--install",
        action="store_true",
        help="with --envelope: write aircraft/<airframe>/gains.toml and gain_schedule.xml (the shipped files)",
    )
    p.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="DIR",
        help="with --envelope: write plots and report.md to DIR",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="with --envelope: worker processes (default: all CPUs)",
    )
    p.add_argument("--no-sweep", action="store_true", help="with --envelope: skip the uncertainty sweep")
    p.add_argument("--gm-db", type=float, default=GM_DB_DEFAULT, help="gain margin target [dB] (6)")
    p.add_argument("--pm-deg", type=float, default=PM_DEG_DEFAULT, help="phase margin target [deg] (45)")
    p.add_argument(
        "--overshoot", type=float, default=OVERSHOOT_PCT_DEFAULT, help="step overshoot limit [%%] (15)"
    )
    p.add_argument(
        "--category",
        choices=CATEGORY_CHOICES,
        default="A",
        help="MIL-F-8785C flight-phase category of the flying-qualities report (A)",
    )
    p.add_argument(
        "--guidance-dt",
        type=float,
        default=GUIDANCE_DT_S_DEFAULT,
        metavar="S",
        help="outer-loop period [s] (0.05)",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.envelope:
        from uavsim.tuning.envelope_command import run_envelope

        return run_envelope(args)
    from uavsim.tuning.command import run

    return run(args)
