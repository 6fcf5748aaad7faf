"""Figures of merit of a run, as reported in summary.json and compared with the paper (Sec. 6)."""

from __future__ import annotations

import math

import numpy as np
from omp_control.config import build_path
from omp_control.paths import closest_along, ReferencePath
from omp_sim.lowpass import CUTOFF, lowpass
from omp_sim.trajectory import Trajectory

#: The convergence band: |e_x| and |e_y| within 1 mm, |e_theta| within 1 deg.
POSITION_TOLERANCE = 1e-3  # [m]
HEADING_TOLERANCE = math.radians(1.0)  # [rad]
BAND = np.array([POSITION_TOLERANCE, POSITION_TOLERANCE, HEADING_TOLERANCE])  # [m, m, rad]
#: The late window starts here: the errors "go to zero from about 4 seconds" (the paper), and
#: at 10 s every run this project makes has settled (any floor, law or track it models).
LATE_FROM = 10.0  # [s]
STEADY_WINDOW = 10.0  # [s] steady-state figures are means over the last 10 s of a run
# [s] "after convergence" when the band never holds (the paper: zero from ~4 s)
FALLBACK_FROM = 5.0
MIN_SPAN = 2.0  # [s] the least stretch of a converged run that steady figures are taken over
MIN_RANGE_SPAN = 0.5  # [s] the least stretch a speed range is taken over

#: What the paper reports (Sec. 6, Figs 9-17; docs/paper.md).
PAPER = {
    'convergence_time_s': 4.0,  # "errors go to zero from about 4 seconds"
    'steady_wheel_speeds_rad_s': (0.2056, -0.0929, 0.5120),
    'steady_linear_velocity_m_s': 0.0127,
    'steady_angular_velocity_rad_s': 0.0423,
    'error_band': {'x_m': 2.96e-3, 'y_m': 2.17e-3, 'theta_rad': math.radians(2.89)},  # experiment
    'linear_velocity_band_m_s': (0.0115, 0.0159),  # experiment, Fig 16
    'angular_velocity_band_rad_s': (0.0407, 0.0482),  # experiment, Fig 17
}


#: The paper's case (Sec. 6): its circle at its speed. Only a run of it is compared with the paper.
PAPER_CASE = {'path.type': 'circle', 'path.radius': 0.3, 'path.center': [0.0, 0.0],
              'path.direction': 'ccw', 'reference.v_R': 0.0127}


def is_papers_case(params: dict) -> bool:
    """Return whether the parameters run the paper's case (its path and speed, any gains)."""
    return all(params.get(name) == value for name, value in PAPER_CASE.items())


def window_errors(t: np.ndarray, e_p: np.ndarray, start: float) -> tuple | None:
    """
    Return the largest |e| and the RMS e per column over the rows from ``start`` [s] on.

    t (N,) [s]; e_p (N, k) errors in any units (rows with a NaN, no measurement, are left
    out). Two arrays (k,) in the units of e_p, or None when no row is left.
    """
    rows = (t >= start) & np.all(np.isfinite(e_p), axis=1)
    if not rows.any():
        return None
    e = np.abs(e_p[rows])
    return e.max(axis=0), np.sqrt((e**2).mean(axis=0))


def convergence_time(t: np.ndarray, e_p: np.ndarray) -> float | None:
    """First time after which the errors stay in the 1 mm / 1 deg band to the end, or None."""
    inside = np.all(np.abs(e_p) <= BAND, axis=1)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def control_metrics(t: np.ndarray, e_p: np.ndarray, u: np.ndarray, u_max: float) -> dict:
    """
    Return the figures that compare control laws on one run, per axis x, y, theta.

    t (N,) [s]; e_p (N, 3) [m, m, rad]; u (N, 3) the applied voltages [V]; u_max [V]. The
    integrals are trapezoidal over the rows with finite errors: IAE = int |e| dt [m s, rad s],
    ISE = int e^2 dt [m^2 s, rad^2 s], ITAE = int t |e| dt [m s^2, rad s^2]; the control
    energy int |u|^2 dt [V^2 s]; the share of periods with a wheel at the supply; the
    convergence time (the 1 mm / 1 deg band to the end, or None: not converged) and the
    largest and RMS errors from it.
    """
    rows = np.all(np.isfinite(e_p), axis=1)
    t, e, u = t[rows], e_p[rows], u[rows]
    t_c = convergence_time(t, e) if t.size else None
    after = window_errors(t, e, t_c) if t_c is not None else None
    axes = ('x', 'y', 'theta')
    out = {
        'iae': dict(zip(axes, np.trapezoid(np.abs(e), t, axis=0).tolist())),
        'ise': dict(zip(axes, np.trapezoid(e * e, t, axis=0).tolist())),
        'itae': dict(zip(axes, np.trapezoid(t[:, None] * np.abs(e), t, axis=0).tolist())),
        'energy_v2_s': float(np.trapezoid((u * u).sum(axis=1), t)),
        'saturated_share': float(np.mean(np.abs(u).max(axis=1) >= u_max * (1 - 1e-9)))
        if t.size else 0.0,
        'convergence_time_s': t_c,
        'converged': t_c is not None,
        'max_after_convergence': None,
        'rms_after_convergence': None,
    }
    if after is not None:
        out['max_after_convergence'], out['rms_after_convergence'] = (
            dict(zip(axes, a.tolist())) for a in after)
    return out


#: The figures of the paper's experiment (Figs 13-17), in ``experiment_figures``' order
EXPERIMENT_FIGURES = ('max_abs_e_x_m', 'max_abs_e_y_m', 'max_abs_e_theta_rad', 'speed_range_m_s',
                      'angular_speed_range_rad_s')


def paper_experiment_figures() -> np.ndarray:
    """Return the paper's experiment as ``experiment_figures`` (Figs 13-17) [m, m, rad, .., ..]."""
    band = PAPER['error_band']
    v, w = PAPER['linear_velocity_band_m_s'], PAPER['angular_velocity_band_rad_s']
    return np.array([band['x_m'], band['y_m'], band['theta_rad'], v[1] - v[0], w[1] - w[0]])


def experiment_figures(result: Trajectory, start: float = LATE_FROM,
                       cutoff: float | None = None) -> np.ndarray | None:
    """
    Return what the paper's experiment plots of a camera run, from ``start`` [s], or None.

    As a real platform can know them: the largest |e_x|, |e_y|, |e_theta| the master measured
    (eq 25, from the camera's e1, e2, e3 and the compass; Figs 13-15), and the widths of the
    ranges of the speed and the angular speed of eq 6 from the wheels (Figs 16-17), in the
    order of EXPERIMENT_FIGURES [m, m, rad, m/s, rad/s]. Raw, or with ``cutoff`` [Hz] as the
    paper's were, "filtered by low pass filter" (Sec. 6): each whole series through
    omp_sim.lowpass, then the window. None when the run has no measured errors from ``start``.
    """
    if 'e_x_meas' not in result.columns:
        raise ValueError("experiment_figures needs a run with the master's measurements")
    after = result.t >= start
    measured = result.array('e_x_meas', 'e_y_meas', 'e_theta_meas')
    if not np.all(np.isfinite(measured[after]), axis=1).any():
        return None
    velocity = result.velocity()
    speeds = np.column_stack([np.hypot(velocity[:, 0], velocity[:, 1]), velocity[:, 2]])
    if cutoff is not None:
        period = float(np.median(np.diff(result.t)))  # [s]
        measured, speeds = lowpass(measured, period, cutoff), lowpass(speeds, period, cutoff)
    measured = measured[after]
    measured = measured[np.all(np.isfinite(measured), axis=1)]  # periods without the line
    return np.concatenate([np.abs(measured).max(axis=0), np.ptp(speeds[after], axis=0)])


def experiment_comparison(result: Trajectory, cutoff: float = CUTOFF) -> dict | None:
    """
    Return the experiment's five figures of a camera run beside the paper's, or None.

    By EXPERIMENT_FIGURES' name: ``raw`` and ``filtered`` (``experiment_figures`` without and
    with the ``cutoff`` [Hz]), the ``paper``'s, and ``ratio``, each of ours over the paper's
    (raw and filtered); with the window's start ``from_s`` and the ``lowpass_hz``. None for a
    run without the master's measurements from LATE_FROM.
    """
    if 'e_x_meas' not in result.columns:
        return None
    raw = experiment_figures(result)
    if raw is None:
        return None
    try:
        filtered = experiment_figures(result, cutoff=cutoff)
    except ValueError:  # too few measurements to filter
        return None
    paper = paper_experiment_figures()
    return {
        'from_s': LATE_FROM, 'lowpass_hz': cutoff,
        'figures': {name: {
            'raw': float(r), 'filtered': float(f), 'paper': float(p),
            'ratio': {'raw': float(r / p), 'filtered': float(f / p)}}
            for name, r, f, p in zip(EXPERIMENT_FIGURES, raw, filtered, paper)}}


def summarize(
    t: np.ndarray, e_p: np.ndarray, wheel_speeds: np.ndarray, velocity: np.ndarray
) -> dict:
    """
    Return the summary.json figures from a run's time series.

    t (N,) [s]; e_p (N, 3) [m, m, rad]; wheel_speeds (N, 3) [rad/s]; velocity (N, 3), the
    platform's q_C' [m/s, m/s, rad/s]. Rows with NaN errors (no measurement) are skipped.
    When the 1 mm / 1 deg band never holds to the end (a noisy run), ``convergence_time_s``
    is None and the "after convergence" figures are taken from t >= FALLBACK_FROM; the key
    ``after_convergence_from`` says which was used. The velocity ranges (to set beside the
    paper's experimental bands) start at the later of that and FALLBACK_FROM: the velocity
    settles after the posture does.
    """
    t_c = convergence_time(t, e_p)
    notes = []
    # steady figures: over the last STEADY_WINDOW, and only after convergence
    steady_from = max(t[-1] - STEADY_WINDOW, t_c if t_c is not None else math.inf)
    steady = t >= steady_from
    has_steady = t_c is not None and t[-1] - steady_from >= MIN_SPAN
    if t_c is None:
        notes.append('no steady figures: the errors never stayed in the 1 mm / 1 deg band')
    elif not has_steady:
        notes.append(f'no steady figures: the run ends {t[-1] - t_c:.3g} s after converging '
                     f'(at least {MIN_SPAN:g} s needed)')
    start = t_c if t_c is not None else FALLBACK_FROM
    err = window_errors(t, e_p, start)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])

    def per_axis(values):
        return None if values is None else dict(zip(('x_m', 'y_m', 'theta_rad'), values))

    def span(values):
        return [float(values.min()), float(values.max())] if values.size else None

    ranges_from = max(start, FALLBACK_FROM)
    ranged = t >= ranges_from
    if t[-1] - ranges_from < MIN_RANGE_SPAN:
        ranged = np.zeros_like(ranged)
        notes.append(f'no speed ranges: the run has less than {MIN_RANGE_SPAN:g} s after '
                     f'{ranges_from:g} s')
    return {
        'convergence_time_s': t_c,
        'after_convergence_from': 'convergence_time' if t_c is not None else
                                  f't >= {FALLBACK_FROM:g} s',
        'steady_wheel_speeds_rad_s': wheel_speeds[steady].mean(axis=0).tolist() if has_steady
        else None,
        'steady_linear_velocity_m_s': float(speed[steady].mean()) if has_steady else None,
        'steady_angular_velocity_rad_s': float(velocity[steady, 2].mean()) if has_steady else None,
        'max_abs_error_after_convergence': per_axis(None if err is None else err[0].tolist()),
        'rms_error_after_convergence': per_axis(None if err is None else err[1].tolist()),
        'velocity_ranges_from_s': ranges_from,
        'linear_velocity_range_after_convergence_m_s': span(speed[ranged]),
        'angular_velocity_range_after_convergence_rad_s': span(velocity[ranged, 2]),
        'notes': notes,
    }


def stop_events(t: np.ndarray, stopped: np.ndarray, position: np.ndarray,
                velocity: np.ndarray, rest_speed: float, rest_rate: float) -> list[dict]:
    """
    Return each controlled stop of a run: when, from what speed, how far and long to rest.

    t (N,) [s]; stopped (N,) bool, the periods the master stopped the platform in; position
    (N, 2) [m]; velocity (N, 3) [m/s, m/s, rad/s]. A stop is a stretch of stopped periods; the
    platform is at rest from the first of them with its speed under twice rest_speed [m/s] and
    its turn rate under twice rest_rate [rad/s] (the band the brake holds it in: it keeps to
    0 V until its estimate passes twice the limits, omp_control.stop); the distance is the
    path from the stop's first period to that one. ``rest_s`` and ``distance_m`` are None if it
    never came to rest, ``resumed_s`` None if it never drove again.
    """
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    resting = (speed < 2 * rest_speed) & (np.abs(velocity[:, 2]) < 2 * rest_rate)
    path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(position, axis=0).T))])
    edges = np.diff(np.concatenate([[0], stopped.astype(np.int8), [0]]))
    events = []
    for k0, k1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        rest = np.flatnonzero(resting[k0:k1])
        kr = k0 + rest[0] if rest.size else None
        events.append({
            'at_s': float(t[k0]), 'speed_m_s': float(speed[k0]),
            'rest_s': None if kr is None else float(t[kr] - t[k0]),
            'distance_m': None if kr is None else float(path[kr] - path[k0]),
            'resumed_s': float(t[k1]) if k1 < len(t) else None})
    return events


def failure(stops: list[dict], line_seen: bool | None = None) -> str | None:
    """
    Return why a run failed: it had to stop and never drove again (or never came to rest).

    ``line_seen`` False: the camera never saw the line, so the platform never started.
    """
    if stops and line_seen is False:
        return 'the line was never in view: the platform stayed stopped from the start'
    for stop in stops:
        if stop['rest_s'] is None and stop['resumed_s'] is None:
            return f"stopped at {stop['at_s']:.3f} s and never came to rest"
    if stops and stops[-1]['resumed_s'] is None:
        return f"stopped at {stops[-1]['at_s']:.3f} s and never drove again"
    return None


def goal_reached(stops: list[dict], result: Trajectory, path: ReferencePath,
                 params: dict) -> dict | None:
    """
    Return the last stop as the end of an open path reached, or None if it is not that.

    On an open path the line ends, the camera loses it and the master stops the platform: a
    goal reached, not a failure, when the stop came to rest for good with the path's end in
    the camera's view (within the floor footprint's half diagonal, from the point under
    the image centre) at the last frame that saw the line. The stop's figures, and how far
    from the end the platform came to rest.
    """
    if path.closed or not stops or 'camera.width' not in params:
        return None
    last = stops[-1]
    if last['resumed_s'] is not None or last['rest_s'] is None:
        return None
    end = path.sample(path.length)
    x, y, theta = (result.columns[k] for k in ('x', 'y', 'theta'))
    k0 = int(np.searchsorted(result.t, last['at_s']))
    kr = int(np.searchsorted(result.t, last['at_s'] + last['rest_s']))
    found = result.columns.get('line_found')
    if found is not None:  # the last frame that saw the line: the master held it from there
        seen = np.flatnonzero(found[:k0] == 1.0)
        k0 = int(seen[-1]) if seen.size else k0
    dx, dy = params['camera.mount_offset']  # [m] platform frame
    view_x = x[k0] + dx * np.cos(theta[k0]) - dy * np.sin(theta[k0])
    view_y = y[k0] + dx * np.sin(theta[k0]) + dy * np.cos(theta[k0])
    reach = 0.5 * params['camera.metres_per_pixel'] * math.hypot(
        params['camera.width'], params['camera.height'])  # [m]
    if math.hypot(float(end.x) - view_x, float(end.y) - view_y) > reach:
        return None
    return {**last, 'end_distance_m': math.hypot(float(end.x) - x[kr], float(end.y) - y[kr])}


def along_track_error(result: Trajectory, path: ReferencePath) -> tuple[float, float] | None:
    """
    Return how far the master's along-track estimate strays: (largest |error| [m], from [s]).

    Against the arc length of the path's point nearest the platform, over t >= LATE_FROM
    (10 s), or over the whole run if it is shorter; on a closed path the shorter way round.
    None without estimates (the ground-truth source).
    """
    s_est = result.columns.get('s_est')
    if s_est is None or not np.any(np.isfinite(s_est)):
        return None
    start = LATE_FROM if result.t[-1] > LATE_FROM else 0.0
    rows = (result.t >= start) & np.isfinite(s_est)
    if not rows.any():  # estimates only before LATE_FROM (the camera lost after it)
        return None
    truth = closest_along(path, result.columns['x'], result.columns['y'],
                          result.columns['theta'])[rows]  # on its branch
    err = s_est[rows] - truth
    if path.closed:
        err = np.mod(err + path.length / 2, path.length) - path.length / 2
    return float(np.abs(err).max()), start


def trajectory_summary(result: Trajectory, params: dict) -> dict:
    """
    Return ``summarize`` of a run's trajectory, with its controlled stops and whether it failed.

    The true errors, wheel speeds and velocity; the stops (``stop_events``, at rest under the
    run's ``params`` master.rest_speed and master.rest_rate) where the run has the master's
    measurements: a period is stopped when the master measured no e_p; the last stop at the
    end of an open path is the goal reached (``goal_reached``), not a failure; with the
    camera's ``line_found``, a run whose camera never saw the line says so; with the camera, how
    far the along-track estimate strays (``along_track_error``); and under ``control`` the
    figures that compare control laws (``control_metrics``); on the paper's case
    (``is_papers_case``), under ``experiment``, its five figures raw and filtered beside the
    paper's (``experiment_comparison``; None for a run without the camera).
    """
    rest_speed, rest_rate = params['master.rest_speed'], params['master.rest_rate']
    along = along_track_error(result, build_path(params))
    velocity = result.velocity()
    summary = summarize(
        result.t, result.array('e_x', 'e_y', 'e_theta'), result.array('w1', 'w2', 'w3'),
        velocity)
    stops = []
    if 'e_x_meas' in result.columns:
        stops = stop_events(result.t, np.isnan(result.columns['e_x_meas']),
                            result.array('x', 'y'), velocity, rest_speed, rest_rate)
    summary['along_track_error_max_m'], summary['along_track_error_from_s'] = (
        along if along is not None else (None, None))
    summary['stops'] = stops
    seen = result.columns.get('line_found')
    goal = goal_reached(stops, result, build_path(params), params)
    summary['goal_reached'] = goal
    summary['failed'] = failure(stops[:-1] if goal else stops,
                                None if seen is None else bool(np.any(seen == 1.0)))
    summary['control'] = control_metrics(
        result.t, result.array('e_x', 'e_y', 'e_theta'), result.array('u1', 'u2', 'u3'),
        params['plant.u_max'])
    summary['experiment'] = experiment_comparison(result) if is_papers_case(params) else None
    return summary
