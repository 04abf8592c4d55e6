"""`m4 sitl`: the SITL serving MAVLink like PX4 SITL, until Ctrl-C / SIGTERM.

Like PX4 SITL, each instance keeps its storage without being asked, in ./m4-sitl/<instance>
(or --storage DIR, or --log-dir DIR): parameters (params.json + the previous copy),
missions / fence / rally (two slots each, like PX4's dataman) and one ULog per armed flight
under log/YYYY-MM-DD/HH_MM_SS.ulg (SDLOG_MODE), served over the MAVLink log protocol.
--log-dir also records the whole session (flight.ulg, flight.tlog, inputs.jsonl) for replay.
"""
from __future__ import annotations

import os
import signal
import sys
import time


def _report_rtf(rtf, sim) -> None:
    """The machine cannot keep the asked pace: say so on the console and to the GCS."""
    said = rtf.update(time.perf_counter(), sim.now_us)
    if said is None:
        return
    from flightstack.topics import StatusText
    text, warning = said
    print(f"m4 sitl: {text}" + (" (the machine is busy: simulated time runs slower than asked)"
                                if warning else ""), file=sys.stderr, flush=True)
    sim.bus.publish(StatusText(sim.now_us, text, 4 if warning else 6))  # MAV_SEVERITY_WARNING / INFO


def serve(speed: float = 1.0, duration_s: float | None = None, articulation: str = "full", seed: int = 0,
          params: dict | None = None, log_dir: str | None = None, truth_state: bool = False,
          signing_key: str | None = None, config: str = "fault_tolerant", storage_dir: str | None = None,
          ready_file: str | None = None, instance: int = 0, view: bool = False) -> int:
    from flightstack.logger.flight_logs import FlightLogs
    from flightstack.topics import StatusText
    from mavlink.protocols.log import LogDirectory
    from mavlink.endpoint import MavlinkEndpoint
    from sitl.sim import SimOptions, Simulation

    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)

    if log_dir:
        os.makedirs(log_dir, exist_ok=True)
    storage_dir = os.path.abspath(storage_dir or log_dir or default_storage_dir(instance))
    os.makedirs(storage_dir, exist_ok=True)
    params = dict(params or {})
    if instance:
        params.setdefault("MAV_SYS_ID", 1 + instance)  # as PX4 SITL instances
    sim = Simulation(SimOptions(articulation=articulation, config=config, seed=seed,
                                truth_state=truth_state, params=params, speed=speed,
                                storage_dir=storage_dir,
                                param_file=os.path.join(storage_dir, "params.json"),
                                journal_path=os.path.join(log_dir, "inputs.jsonl") if log_dir else None))
    rec = None
    if log_dir:  # the ground truth replay compares against
        from sitl.scenarios.recorder import FlightRecorder
        rec = FlightRecorder()
        sim.bus.taps.append(rec)
    ulog = None
    tlog_path = os.path.join(log_dir, "flight.tlog") if log_dir else None
    if log_dir:
        from flightstack.logger.ulog_logger import UlogLogger
        ulog = UlogLogger(os.path.join(log_dir, "flight.ulg"), sim.params,
                          info={"sys_name": "M4", "seed": str(seed)})
        ulog.attach(sim.bus)
    flights = FlightLogs(storage_dir, sim.params, info={"sys_name": "M4", "seed": str(seed)})
    sim.bus.taps.append(flights.tap)
    if signing_key:
        from mavlink.protocols.signing import load_key_file
        try:
            provisioned = load_key_file(signing_key)[0] is not None
        except (OSError, ValueError) as e:
            print(f"m4 sitl: cannot read signing key {signing_key}: {e}", file=sys.stderr)
            return 2
        if not provisioned:
            print(f"m4 sitl: no signing key in {signing_key} yet: signing is off until a ground station "
                  f"sends SETUP_SIGNING (the key is then kept there)", file=sys.stderr)
    # SETUP_SIGNING on any link, as PX4 (there is no USB link in SITL to reserve it for).
    endpoint = MavlinkEndpoint(sim.bus, sim.params, tlog=tlog_path, signing_key=signing_key or None,
                               instance=instance,
                               log_storage=LogDirectory(storage_dir, active=lambda: flights.current and flights.current.path))
    endpoint.start()
    view_rec = None
    if view:  # live 3-D view, and flight.rrd beside the logs
        from sitl.viewer import attach as attach_view
        view_rec = attach_view(sim, log_dir, live=True, name=f"m4 sitl {instance}")
    sim.runner.edge = endpoint.poll
    sim.runner.idle = endpoint.serve_logs  # log downloads also while pacing waits
    gcs, api = endpoint.links["gcs"].config, endpoint.links["api"].config
    print(f"m4 sitl: serving MAVLink (GCS udp {gcs.bind_port} -> {gcs.remote_port}, "
          f"API {api.bind_port} -> {api.remote_port}), "
          f"articulation {articulation}, speed {speed:g}x", file=sys.stderr, flush=True)
    print(f"m4 sitl: storage {storage_dir} (parameters, missions, flight logs; SDLOG_MODE "
          f"{flights.mode})", file=sys.stderr, flush=True)
    for e in sim.params.load_errors + sim.stack.navigator.store.load_errors:
        print(f"m4 sitl: {e}", file=sys.stderr, flush=True)
    for e in sim.params.load_errors:  # the navigator says its own to the ground station
        sim.bus.publish(StatusText(sim.now_us, f"Parameter storage: {e}", 4))
    if ready_file:
        open(ready_file, "w").write("ready\n")
    end_us = None if duration_s is None else int(duration_s * 1e6)
    wall0 = time.perf_counter()
    from sitl.realtime import RealTimeMonitor
    rtf = RealTimeMonitor(speed)
    try:
        while not stop["flag"] and (end_us is None or sim.now_us < end_us):
            sim.run_for(0.05)
            _report_rtf(rtf, sim)
    finally:
        endpoint.close()
        flights.close()
        if ulog is not None:
            ulog.close()
        if view_rec is not None:
            view_rec.close()
        sim.close()
        if rec is not None:
            from sitl.scenarios.run_folder import write_trace
            write_trace(log_dir, sim, rec)
    wall = time.perf_counter() - wall0
    print(f"m4 sitl: stopped after {sim.now_us * 1e-6:.1f} s simulated in {wall:.1f} s "
          f"(real-time factor {sim.now_us * 1e-6 / max(wall, 1e-9):.2f})", file=sys.stderr)
    return 0


def default_storage_dir(instance: int = 0) -> str:
    """PX4 SITL keeps each instance in its own working folder (rootfs/<N>); so do we."""
    return os.path.join(os.getcwd(), "m4-sitl", str(int(instance)))
