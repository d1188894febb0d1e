"""drench adapter API for Python: ctypes over libdrench.so's C ABI (drench/drench.h), numpy views of the
shared buffers (no copy on shared memory).

    import numpy as np, drench
    with drench.Participant("water", "shm://demo") as p:       # name, uri: default $DRENCH_PARTICIPANT, $DRENCH_URI
        p.declare(drench.FLUID, inv_mass)                     # inv_mass: (n,) float64
        for w in p.windows_iter():                            # w.index, w.t, w.dt, w.iteration
            x0, x1, im = p.state(n)                           # (n, 3), (n, 3), (n,) views of the buffers
            ...                                               # write x0, the candidate x1, im
            c = p.advance()                                   # structured array: index, kind, value[3]
            touched = c[c["kind"] == drench.VELOCITY]         # v' of the touched points
            p.mass_changes(), p.emitted()                     # wetting: index, mass; position, velocity, mass
            b = p.boundary_samples()                          # coupling.method boundary_particles: (m, 6)

A fluid in the boundary-particle baseline (scene coupling.method "boundary_particles") counts the samples
of the last advance() (positions b[:, :3], velocities b[:, 3:]) in its density and pressure during the next
window, and fills p.reactions(m) ((m, 3), after that window's state(), before its advance()) with the impulse
(N s) it put on each sample.

Errors of the library (a refused declaration, a peer that died or stopped answering, an aborted session) raise
drench.Error (drench.PeerFailed when a peer failed) with drench_last_error()'s text, which names the peer.

libdrench.so is found from $DRENCH_LIBRARY (drench run sets it for the external participants it starts), else
next to this file's installation (PREFIX/share/drench/python -> PREFIX/lib, build/share/drench/python ->
build/lib, a source checkout's build/lib), else next to the drench-coupler on PATH, else by the system loader.
"""
import ctypes
import ctypes.util
import os
import shutil

import numpy as np

FLUID, CLOTH, KINEMATIC = 0, 1, 2
VELOCITY, MASS, EMIT, IMPULSE = 0, 1, 2, 3  # drench_correction.kind
_OK, _FINISHED = 0, 1
_PEER_FAILED = -2

# The C structs as numpy record types (the same layout: natural alignment).
CORRECTION = np.dtype([("index", "<u4"), ("kind", "<u4"), ("value", "<f8", (3,))], align=True)
MASS_CHANGE = np.dtype([("index", "<u4"), ("mass", "<f8")], align=True)
EMISSION = np.dtype([("position", "<f8", (3,)), ("velocity", "<f8", (3,)), ("mass", "<f8")], align=True)


class Error(RuntimeError):
    """A failing drench call; str() is drench_last_error(), which names the peer."""

    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


class PeerFailed(Error):
    """A peer (drench-coupler or another participant) died, stopped answering, or aborted the session."""


class Window(ctypes.Structure):
    _fields_ = [("index", ctypes.c_uint64), ("t", ctypes.c_double), ("dt", ctypes.c_double),
                ("iteration", ctypes.c_uint32)]


def library_candidates():
    """Where libdrench.so is looked for, in order."""
    if os.environ.get("DRENCH_LIBRARY"):
        return [os.environ["DRENCH_LIBRARY"]]
    here = os.path.dirname(os.path.abspath(__file__))
    out = [os.path.join(here, "..", "..", "..", "lib", "libdrench.so"),  # PREFIX/share/drench/python
           os.path.join(here, "..", "build", "lib", "libdrench.so")]    # a source checkout
    coupler = shutil.which("drench-coupler")
    if coupler:
        out.append(os.path.join(os.path.dirname(os.path.realpath(coupler)), "..", "lib", "libdrench.so"))
    system = ctypes.util.find_library("drench")
    if system:
        out.append(system)
    return out


def _load():
    tried = library_candidates()
    for path in tried:
        if os.path.sep not in path or os.path.exists(path):
            lib = ctypes.CDLL(path)
            break
    else:
        raise OSError("drench: libdrench.so not found (tried " + ", ".join(tried) +
                      "); set DRENCH_LIBRARY to its path")
    P, u64, dbl, i32 = ctypes.c_void_p, ctypes.c_uint64, ctypes.c_double, ctypes.c_int
    pp_dbl = ctypes.POINTER(ctypes.POINTER(dbl))
    sig = {
        "drench_connect": (P, [ctypes.c_char_p, ctypes.c_char_p]),
        "drench_declare_repeating": (i32, [P, i32, u64, ctypes.POINTER(dbl), ctypes.POINTER(ctypes.c_int32), u64, i32]),
        "drench_windows": (u64, [P]),
        "drench_dt": (dbl, [P]),
        "drench_next_window": (i32, [P, ctypes.POINTER(Window)]),
        "drench_state": (i32, [P, u64, pp_dbl, pp_dbl, pp_dbl]),
        "drench_advance": (i32, [P, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(u64)]),
        "drench_advance_apply": (i32, [P, ctypes.POINTER(dbl), ctypes.POINTER(dbl), ctypes.POINTER(u64)]),
        "drench_mass_changes": (i32, [P, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(u64)]),
        "drench_emitted": (i32, [P, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(u64)]),
        "drench_boundary_samples": (i32, [P, pp_dbl, ctypes.POINTER(u64)]),
        "drench_reactions": (i32, [P, u64, pp_dbl]),
        "drench_finalize": (None, [P]),
        "drench_last_error": (ctypes.c_char_p, []),
        "drench_version": (ctypes.c_char_p, []),
    }
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    return lib


_lib = _load()


def version():
    """The version of the libdrench.so this module runs with, "MAJOR.MINOR.PATCH"."""
    return _lib.drench_version().decode()


def _check(rc):
    if rc < 0:
        message = _lib.drench_last_error().decode(errors="replace")
        raise (PeerFailed if rc == _PEER_FAILED else Error)(message, rc)
    return rc


def _records(address, count, dtype):
    """A numpy view of `count` records at `address` (the library's memory: valid until the next window)."""
    if count == 0 or not address:
        return np.empty(0, dtype)
    return np.frombuffer((ctypes.c_char * (count * dtype.itemsize)).from_address(address), dtype)


def _doubles(pointer, shape):
    return np.ctypeslib.as_array(pointer, shape=shape) if shape[0] else np.empty(shape)


class Participant:
    """One solver process's membership in a session (drench::Participant)."""

    def __init__(self, name=None, uri=None):
        name = name or os.environ.get("DRENCH_PARTICIPANT")
        uri = uri if uri is not None else os.environ.get("DRENCH_URI", "")
        if not name:
            raise Error("drench.Participant: no name given and DRENCH_PARTICIPANT is not set", -1)
        self.name = name
        self._p = _lib.drench_connect(name.encode(), uri.encode())
        if not self._p:
            raise PeerFailed(_lib.drench_last_error().decode(errors="replace"), _PEER_FAILED)
        self._n = 0

    def declare(self, role, inv_mass, triangles=None, repeats=False):
        """role: FLUID | CLOTH | KINEMATIC; inv_mass: (n,) float64; triangles: (T, 3) int32 for meshes."""
        self._inv_mass = np.ascontiguousarray(inv_mass, dtype=np.float64)
        tri = np.ascontiguousarray(np.empty((0, 3)) if triangles is None else triangles, dtype=np.int32)
        self._n = len(self._inv_mass)
        _check(_lib.drench_declare_repeating(
            self._p, role, self._n, self._inv_mass.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
            tri.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)), len(tri), int(bool(repeats))))

    @property
    def windows(self):
        return _lib.drench_windows(self._p)

    @property
    def dt(self):
        return _lib.drench_dt(self._p)

    def next_window(self):
        """The next window (or the same one with a higher iteration: a repeat), or None when the session is over."""
        w = Window()
        return None if _check(_lib.drench_next_window(self._p, ctypes.byref(w))) == _FINISHED else w

    def windows_iter(self):
        while (w := self.next_window()) is not None:
            yield w

    def state(self, n):
        """x0, x1 ((n, 3) float64) and inv_mass ((n,)): views of this window's buffers, to write."""
        ptrs = [ctypes.POINTER(ctypes.c_double)() for _ in range(3)]
        _check(_lib.drench_state(self._p, n, *[ctypes.byref(q) for q in ptrs]))
        self._n = n
        return _doubles(ptrs[0], (n, 3)), _doubles(ptrs[1], (n, 3)), _doubles(ptrs[2], (n,))

    def advance(self):
        """Publishes the state, waits for the corrections: a CORRECTION record array (touched points only)."""
        address, count = ctypes.c_void_p(), ctypes.c_uint64()
        _check(_lib.drench_advance(self._p, ctypes.byref(address), ctypes.byref(count)))
        return _records(address.value, count.value, CORRECTION)

    def advance_apply(self, x, v):
        """The same, then x = x0 + dt v', v = v' for each touched point (x, v: (n, 3) float64, C order,
        changed in place); returns the number of touched points."""
        for a in (x, v):
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != 3 * self._n:
                raise Error("drench.Participant.advance_apply: x and v must be C-ordered (n, 3) float64 arrays", -1)
        touched = ctypes.c_uint64()
        dp = ctypes.POINTER(ctypes.c_double)
        _check(_lib.drench_advance_apply(self._p, x.ctypes.data_as(dp), v.ctypes.data_as(dp), ctypes.byref(touched)))
        return touched.value

    def mass_changes(self):
        """After advance: this window's MASS_CHANGE records (index, mass in kg), empty without wetting."""
        address, count = ctypes.c_void_p(), ctypes.c_uint64()
        _check(_lib.drench_mass_changes(self._p, ctypes.byref(address), ctypes.byref(count)))
        return _records(address.value, count.value, MASS_CHANGE)

    def emitted(self):
        """After advance: this window's new particles (EMISSION records), empty unless the scene drips."""
        address, count = ctypes.c_void_p(), ctypes.c_uint64()
        _check(_lib.drench_emitted(self._p, ctypes.byref(address), ctypes.byref(count)))
        return _records(address.value, count.value, EMISSION)

    def boundary_samples(self):
        """After advance, in scenes with coupling.method boundary_particles: the meshes' boundary samples for the
        next window, an (m, 6) float64 read-only view (positions [:, :3] in m, velocities [:, 3:] in m/s) of the
        library's memory, valid until the next advance; (0, 6) in other scenes and before the first advance."""
        pointer, count = ctypes.POINTER(ctypes.c_double)(), ctypes.c_uint64()
        _check(_lib.drench_boundary_samples(self._p, ctypes.byref(pointer), ctypes.byref(count)))
        samples = _doubles(pointer, (count.value, 6))
        samples.flags.writeable = False
        return samples

    def reactions(self, m):
        """After this window's state(), before advance(): the (m, 3) float64 view of the buffer to fill with the
        impulse (N s) the fluid put on each sample; m must be len(boundary_samples()) of the last advance."""
        pointer = ctypes.POINTER(ctypes.c_double)()
        _check(_lib.drench_reactions(self._p, m, ctypes.byref(pointer)))
        return _doubles(pointer, (m, 3))

    def finalize(self):
        """Leaves the session (also done by the context manager and the destructor)."""
        if self._p:
            _lib.drench_finalize(self._p)
            self._p = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finalize()

    def __del__(self):
        if getattr(self, "_p", None):
            self.finalize()
