#!/usr/bin/env python3
"""solverdummy.py [NAME [URI]] [--apply]: the smallest fluid participant, in Python (examples/solverdummy.cpp's twin).
100 particles of 1 g fall under gravity (explicit Euler); drench-coupler keeps them from passing through
whatever mesh the scene puts below. NAME and URI default to $DRENCH_PARTICIPANT and $DRENCH_URI (drench run
sets both for the external participants it starts). --apply: the library applies the corrected velocities
(Participant.advance_apply) instead of this script."""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import drench  # noqa: E402


def wetting(p, x, v, inv_mass):
    """Scenes with wetting: the cloth's new masses for touched particles (0: absorbed, removed) and its
    drips (new particles, appended). Returns the new x, v, inv_mass and the number of particles removed."""
    m = p.mass_changes()
    m = m[m["index"] < len(x)]  # the drips' masses come with them
    mass = 1.0 / inv_mass
    mass[m["index"]] = m["mass"]
    drips = p.emitted()
    x = np.vstack([x, drips["position"]])
    v = np.vstack([v, drips["velocity"]])
    mass = np.concatenate([mass, drips["mass"]])
    keep = mass > 0
    return x[keep], v[keep], 1.0 / mass[keep], int(np.count_nonzero(~keep))


def main():
    apply = "--apply" in sys.argv
    args = [a for a in sys.argv[1:] if a != "--apply"]
    name = args[0] if args else os.environ.get("DRENCH_PARTICIPANT", "water")
    uri = args[1] if len(args) > 1 else None
    if name == "--version":
        print("solverdummy.py, running libdrench", drench.version())
        return 0
    n = 100
    i = np.arange(n)
    x = np.column_stack([0.01 * (i % 10) - 0.045, np.full(n, 0.02), 0.01 * (i // 10) - 0.045])
    v = np.zeros((n, 3))
    inv_mass = np.full(n, 1.0 / 0.001)  # 1 g particles
    removed = 0
    try:
        with drench.Participant(name, uri) as p:
            p.declare(drench.FLUID, inv_mass)
            for w in p.windows_iter():
                x0, x1, im = p.state(n)  # written in place: no copy on shared memory
                x0[:] = x
                v[:, 1] -= 9.81 * w.dt  # the "solver": gravity, explicit Euler
                x += w.dt * v
                x1[:] = x
                im[:] = inv_mass
                if apply:  # x = x0 + dt v', v = v' where touched, by the library
                    p.advance_apply(x, v)
                else:
                    c = p.advance()  # blocks; the touched particles' corrected velocities v'
                    vel = c[(c["kind"] == drench.VELOCITY) & (c["index"] < n)]
                    v[vel["index"]] = vel["value"]
                    x[vel["index"]] = x0[vel["index"]] + w.dt * v[vel["index"]]
                x, v, inv_mass, absorbed = wetting(p, x, v, inv_mass)
                n, removed = len(x), removed + absorbed
    except drench.Error as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 3
    lowest = f"{x[:, 1].min():.6g}" if n else "none"
    print(f"{name}: done, lowest particle at y = {lowest}; {removed} particles absorbed, {n} left, "
          f"fluid mass {np.sum(1.0 / inv_mass):.17g} kg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
