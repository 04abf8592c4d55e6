"""`m4 mission|arm|disarm|mode|fault|param`: the small GCS on the command line.

Each command connects (--connect, default the GCS link's remote port udpin:0.0.0.0:14550),
waits for the vehicle's heartbeat, does one thing and prints one line. Failures raise
GcsError (a ValueError with a sentence), which `m4` prints and exits non-zero on.
"""
from __future__ import annotations

import argparse
import fnmatch

from flightstack import mav_enums as mav
from mavlink.gcs import DEFAULT_URL, GcsClient, GcsError

TYPES = {"mission": 0, "fence": 1, "rally": 2}


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", default=DEFAULT_URL, metavar="URL",
                   help=f"pymavlink connection URL (default {DEFAULT_URL}, the GCS link's remote port)")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the vehicle's heartbeat")
    p.add_argument("--sysid", type=int, default=255, help="our MAVLink system id (default 255)")
    p.add_argument("--compid", type=int, default=190, help="our MAVLink component id (default 190)")


def _client(a) -> GcsClient:
    gcs = GcsClient(a.connect, sysid=a.sysid, compid=a.compid)
    try:
        gcs.connect(a.timeout)
    except BaseException:
        gcs.close()
        raise
    return gcs


def cmd_mission(a) -> int:
    from flightstack.lib.mission_files import read_plans, write_plans

    if a.action == "upload":
        if not a.file:
            raise GcsError("mission upload needs a FILE (.plan or .waypoints)")
        plans = read_plans(a.file)
        with _client(a) as gcs:
            done = []
            for name, mt in TYPES.items():
                if mt in plans and (mt == 0 or plans[mt] or a.file.endswith(".plan")):
                    gcs.upload(plans[mt], mt)
                    done.append(f"{len(plans[mt])} {name}")
        print(f"uploaded {', '.join(done)} item(s) from {a.file}")
    elif a.action == "download":
        if not a.file:
            raise GcsError("mission download needs a FILE to write (.plan or .waypoints)")
        with _client(a) as gcs:
            plans = {mt: gcs.download(mt) for mt in TYPES.values()}
        write_plans(a.file, plans)
        print(f"downloaded {len(plans[0])} mission, {len(plans[1])} fence, {len(plans[2])} rally item(s) "
              f"to {a.file}")
    else:
        with _client(a) as gcs:
            gcs.clear(255)
        print("cleared mission, fence and rally points")
    return 0


def cmd_arm(a) -> int:
    with _client(a) as gcs:
        gcs.arm(force=a.force)
    print("armed")
    return 0


def cmd_disarm(a) -> int:
    with _client(a) as gcs:
        gcs.disarm(force=a.force)
    print("disarmed")
    return 0


def cmd_mode(a) -> int:
    with _client(a) as gcs:
        gcs.set_mode(a.name)
    print(f"mode {a.name.upper()} accepted")
    return 0


def cmd_fault(a) -> int:
    if a.loss is not None and not 0.0 <= a.loss <= 1.0:
        raise GcsError(f"--loss {a.loss}: the lost fraction must be within 0..1")
    with _client(a) as gcs:
        if a.off:
            gcs.inject_failure(mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, a.motor)
            what = "off"
        elif a.restore:
            gcs.inject_failure(mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OK, a.motor)
            what = "restored"
        else:
            gcs.inject_failure(mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_SLOW, a.motor, a.loss)
            what = f"losing {a.loss:.0%} of its thrust"
    target = "all motors" if a.motor == 0 else f"motor {a.motor}"
    print(f"{target} {what}")
    return 0


def cmd_param(a) -> int:
    with _client(a) as gcs:
        if a.action == "get":
            print(f"{a.name} = {gcs.param_get(a.name)}")
        elif a.action == "set":
            try:
                value = float(a.value)
            except ValueError:
                raise GcsError(f"{a.value!r} is not a number") from None
            print(f"{a.name} = {gcs.param_set(a.name, value)}")
        else:
            for name, (value, _, _) in gcs.param_list().items():
                if a.pattern is None or fnmatch.fnmatch(name, a.pattern.upper()):
                    print(f"{name:16s} {value}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("mission", help="upload, download or clear the mission / fence / rally plan")
    p.add_argument("action", choices=("upload", "download", "clear"))
    p.add_argument("file", nargs="?", help=".plan (QGroundControl) or .waypoints (QGC WPL 110)")
    _common(p)
    p.set_defaults(func=cmd_mission)

    for name, fn, text in (("arm", cmd_arm, "arm the vehicle"), ("disarm", cmd_disarm, "disarm the vehicle")):
        p = subparsers.add_parser(name, help=text)
        p.add_argument("--force", action="store_true", help="skip checks (PX4's 21196); in the air this kills")
        _common(p)
        p.set_defaults(func=fn)

    p = subparsers.add_parser("mode", help="switch flight mode (PX4 names)")
    p.add_argument("name", help="POSCTL, HOLD/LOITER, MISSION, RTL, LAND, TAKEOFF, OFFBOARD")
    _common(p)
    p.set_defaults(func=cmd_mode)

    p = subparsers.add_parser("fault", help="inject a motor failure (MAV_CMD_INJECT_FAILURE, needs SYS_FAILURE_EN=1)")
    p.add_argument("--motor", type=int, required=True, help="1-based motor, 0 = all")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--off", action="store_true", help="complete loss")
    g.add_argument("--loss", type=float, help="lose this fraction of thrust (0..1)")
    g.add_argument("--restore", action="store_true", help="clear the failure")
    _common(p)
    p.set_defaults(func=cmd_fault)

    p = subparsers.add_parser("param", help="get, set or list parameters")
    p.add_argument("action", choices=("get", "set", "list"))
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?")
    _common(p)
    p.set_defaults(func=_param_checked)


def _param_checked(a) -> int:
    if a.action in ("get", "set") and not a.name:
        raise GcsError(f"param {a.action} needs a NAME")
    if a.action == "set" and a.value is None:
        raise GcsError("param set needs NAME and VALUE")
    a.pattern = a.name if a.action == "list" else None
    return cmd_param(a)
