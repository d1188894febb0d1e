#!/usr/bin/env python3
"""A Python fluid in the boundary-particle baseline (test_external.cpp, coupling.method boundary_particles):
it checks the boundary samples drench.Participant.boundary_samples() gives against the scene's cloth and
answers each with a fixed impulse through drench.Participant.reactions().

  boundary_fluid.py NAME URI --size SX SZ --cells NX NZ --spacing S --impulse JY [--no-reactions]

The scene: no gravity, one cloth grid at y = 0 (SX x SZ, NX x NZ cells, centred at the origin, pinned
nowhere), coupling.boundary_spacing S. The fluid is one particle at rest far above the cloth; in every window
from the second on it reports the impulse (0, JY, 0) N s on each sample (--no-reactions: it reports none, and
the coupler must refuse it). Prints "NAME: sent J = [x, y, z] N s in K windows" (repr of the floats) at the
end. Any check that fails: a message and exit 1; a drench.Error: "NAME: drench.CLASS: MESSAGE", exit 3.
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
import drench  # noqa: E402


class CheckFailed(Exception):
    pass


def check(condition, what):
    if not condition:
        raise CheckFailed(what)


def raises(f, text):
    """f() raises drench.Error whose message holds `text`."""
    try:
        f()
    except drench.Error as e:
        check(text in str(e), f"expected an error with '{text}', got '{e}'")
        return
    raise CheckFailed(f"expected drench.Error with '{text}', nothing raised")


def segments(length, spacing):
    """The cuts of an edge: steps no longer than the spacing (docs/method.md, the baseline's sampling)."""
    return max(1, math.ceil(length / spacing - 1e-9))


def expected_count(sx, sz, nx, nz, spacing):
    """Samples of a grid of nx x nz quads, each cut by one diagonal: its vertices, the inner points of each
    edge, and the inner points of each triangle's lattice of its longest edge's (the diagonal's) step."""
    a, b = sx / nx, sz / nz
    ka, kb, kd = segments(a, spacing), segments(b, spacing), segments(math.hypot(a, b), spacing)
    vertices = (nx + 1) * (nz + 1)
    edges = nx * (nz + 1) * (ka - 1) + nz * (nx + 1) * (kb - 1) + nx * nz * (kd - 1)
    inner = 2 * nx * nz * (kd - 1) * (kd - 2) // 2
    return vertices + edges + inner


def check_first_samples(b, sx, sz, nx, nz):
    """The cloth at rest in its start shape: every sample on the grid (y = 0, inside the rectangle, at rest),
    every vertex and every midpoint of an axis-aligned edge among them."""
    check(np.all(np.abs(b[:, 1]) <= 1e-12), f"samples off the cloth's plane y = 0: {b[np.abs(b[:, 1]) > 1e-12]}")
    check(np.all(np.abs(b[:, 0]) <= sx / 2 + 1e-12) and np.all(np.abs(b[:, 2]) <= sz / 2 + 1e-12),
          "samples outside the cloth's rectangle")
    check(np.all(np.abs(b[:, 3:]) <= 1e-12), "samples of a cloth at rest move")
    gx, gz = np.linspace(-sx / 2, sx / 2, nx + 1), np.linspace(-sz / 2, sz / 2, nz + 1)
    mx, mz = (gx[:-1] + gx[1:]) / 2, (gz[:-1] + gz[1:]) / 2
    points = [(x, z) for x in gx for z in gz] + [(x, z) for x in mx for z in gz] + [(x, z) for x in gx for z in mz]
    for x, z in points:
        d = np.hypot(b[:, 0] - x, b[:, 2] - z)
        check(d.min() <= 1e-12, f"no sample at the grid point ({x}, 0, {z})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("name")
    ap.add_argument("uri")
    ap.add_argument("--size", type=float, nargs=2, required=True)
    ap.add_argument("--cells", type=int, nargs=2, required=True)
    ap.add_argument("--spacing", type=float, required=True)
    ap.add_argument("--impulse", type=float, required=True)
    ap.add_argument("--no-reactions", action="store_true")
    a = ap.parse_args()
    (sx, sz), (nx, nz) = a.size, a.cells
    m_expected = expected_count(sx, sz, nx, nz, a.spacing)
    x = np.array([[0.0, 0.5, 0.0]])  # one particle of 1 g, at rest far above the cloth
    inv_mass = np.array([1000.0])
    sent, windows_sent, last_speed = np.zeros(3), 0, 0.0
    try:
        p = drench.Participant(a.name, a.uri)
        with p:
            p.declare(drench.FLUID, inv_mass)
            for w in p.windows_iter():
                b = p.boundary_samples()  # the samples of the last advance: none before the first
                if w.index == 0:
                    check(b.shape == (0, 6), f"window 0: samples before any advance: {b.shape}")
                else:
                    check(b.shape == (m_expected, 6), f"window {w.index}: {b.shape[0]} samples, the scene "
                                                      f"gives {m_expected}")
                    raises(lambda: p.reactions(len(b)), "reactions() before state()")
                if w.index == 1:
                    check_first_samples(b, sx, sz, nx, nz)
                    try:
                        b[0, 0] = 1.0
                        raise CheckFailed("the samples' view is writable")
                    except ValueError:
                        pass
                last_speed = float(np.mean(b[:, 4])) if len(b) else 0.0
                x0, x1, im = p.state(1)
                x0[:], x1[:], im[:] = x, x, inv_mass
                if len(b) and not a.no_reactions:
                    raises(lambda: p.reactions(len(b) + 1),
                           f"reactions({len(b) + 1}): the last corrections brought {len(b)} boundary samples")
                    r = p.reactions(len(b))
                    check(r.shape == (len(b), 3), f"reactions view {r.shape}")
                    r[:] = (0.0, a.impulse, 0.0)
                    sent += r.sum(axis=0)
                    windows_sent += 1
                c = p.advance()
                check(len(c) == 0, f"window {w.index}: the baseline sends a fluid no corrections, got {len(c)}")
    except drench.Error as e:
        print(f"{a.name}: drench.{type(e).__name__}: {e}", file=sys.stderr)
        return 3
    except CheckFailed as e:
        print(f"{a.name}: check failed: {e}", file=sys.stderr)
        return 1
    # Negative controls: a finalized participant is the C ABI's NULL.
    try:
        raises(p.boundary_samples, "drench_boundary_samples: NULL argument")
        raises(lambda: p.reactions(1), "drench_reactions: NULL argument")
        check(a.impulse == 0 or last_speed * a.impulse > 0,
              f"the cloth's samples do not move with the impulses: mean v_y {last_speed}")
    except CheckFailed as e:
        print(f"{a.name}: check failed: {e}", file=sys.stderr)
        return 1
    print(f"{a.name}: sent J = [{sent[0]!r}, {sent[1]!r}, {sent[2]!r}] N s in {windows_sent} windows; "
          f"{m_expected} samples; mean sample v_y {last_speed!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
