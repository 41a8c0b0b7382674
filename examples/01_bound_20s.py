"""Bound at 2.4 m/s for 20 s from a standing start, headless, and print the run log."""

from __future__ import annotations

import time

import numpy as np

from sim.simulator import Simulator


def main(duration_s: float = 20.0, speed_mps: float = 2.4) -> None:
    sim = Simulator(seed=0)
    sim.reset(speed_mps, standing=True)
    log = []
    t0 = time.perf_counter()
    while sim.time_s < duration_s - 1e-9 and not sim.fell:
        sim.step()
        q = sim.data.qpos
        log.append((sim.time_s, q[0], q[1], q[2]))
    wall = time.perf_counter() - t0
    t, x, z, pitch = np.array(log).T
    last = t >= duration_s / 2
    strides = [r for r in sim.strides if r.t_start_s >= duration_s / 2]
    periods = np.array([r.duration_s for r in strides])
    speeds = np.array([r.mean_speed_mps for r in strides])
    print(
        f"simulated {t[-1]:.2f} s in {wall:.2f} s wall (RTF {t[-1] / wall:.1f}), fell: {sim.fell}"
    )
    print(
        f"strides: {len(sim.strides)}; body-ground contacts: "
        f"{sum(e.kind == 'body_ground' for e in sim.contact_events)}"
    )
    v = (x[last][-1] - x[last][0]) / (t[last][-1] - t[last][0])
    print(f"mean speed over the last {duration_s / 2:g} s: {v:.3f} m/s (command {speed_mps})")
    print(f"stride speed (last half): {speeds.min():.2f} … {speeds.max():.2f} m/s")
    print(
        f"pitch range: {np.degrees(pitch.min()):+.1f}° … {np.degrees(pitch.max()):+.1f}° "
        f"(last half {np.degrees(pitch[last].min()):+.1f}° … {np.degrees(pitch[last].max()):+.1f}°)"
    )
    print(f"torso height (last half): {z[last].min():.3f} … {z[last].max():.3f} m")
    print(
        f"stride period (last half): {periods.mean() * 1e3:.1f} ± {periods.std() * 1e3:.1f} ms "
        f"(model T* = {sim.gait.stride_period_s * 1e3:.0f} ms)"
    )
    hind = np.array([r.hind_touchdown_s - r.t_start_s for r in strides])
    print(
        f"hind touchdown after front: {hind.mean() * 1e3:.1f} ± {hind.std() * 1e3:.1f} ms "
        f"(model t2 = {(sim.gait.stance_duration_s + sim.gait.aerial_duration_s) * 1e3:.0f} ms)"
    )
    peak = np.array([r.peak_force_n for r in strides])
    print(
        f"peak vertical force per stride: {peak.mean():.0f} N; torque saturation in "
        f"{sum(r.torque_saturated for r in sim.strides)} strides"
    )


if __name__ == "__main__":
    main()
