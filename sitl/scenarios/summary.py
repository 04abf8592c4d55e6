"""The one-line-per-run table `m4 scenario` and `m4 fly` print."""
from __future__ import annotations

_COLUMNS = (  # header, width, metric key or function, format
    ("scenario", 22, "scenario", "{}"),
    ("result", 10, lambda m: {True: "PASS", False: "FAIL"}.get(m.get("passed"), "UNCHECKED"), "{}"),
    ("tilt deg", 9, lambda m: m.get("max_tilt_after_fault_deg") if m.get("faults") else m.get("max_tilt_deg"), "{:.1f}"),
    ("xtrack m", 9, "cross_track_peak_m", "{:.2f}"),
    ("wp m", 6, lambda m: max(m["waypoint_errors_m"]) if m.get("waypoint_errors_m") else None, "{:.2f}"),
    ("land m", 7, "final_pos_err_m", "{:.2f}"),
    ("yaw-rec s", 10, "yaw_rate_recovery_s", "{:.2f}"),
    ("detect ms", 10, lambda m: _detections_ms(m.get("faults") or []), "{}"),
    ("turn v_min", 11, "turn_min_speed_m_s", "{:.1f}"),
    ("nmpc ms med/p99", 16, lambda m: (m.get("nmpc_solve_ms") or {}).get("median") and
     "{:.2f}/{:.2f}".format(m["nmpc_solve_ms"]["median"], m["nmpc_solve_ms"]["p99"]), "{}"),
    ("ekf pos m", 10, lambda m: (m.get("estimator") or {}).get("pos_rms_m"), "{:.3f}"),
    ("rtf", 5, "rtf", "{:.1f}"),
)


def _detections_ms(faults: list[dict]) -> str | None:
    """Each fault's detection time in ms ('-' never detected), e.g. '8/130/6'."""
    if not faults:
        return None
    return "/".join("-" if f.get("detection_s") is None else f"{1000 * f['detection_s']:.0f}" for f in faults)


def summary_header() -> str:
    return "".join(h.ljust(w) for h, w, _, _ in _COLUMNS)


def summary_row(m: dict) -> str:
    cells = []
    for _, w, key, fmt in _COLUMNS:
        v = key(m) if callable(key) else m.get(key)
        cells.append(("-" if v is None else fmt.format(v)).ljust(w))
    return "".join(cells)
