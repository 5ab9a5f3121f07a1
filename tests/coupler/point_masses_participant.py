#!/usr/bin/python3
"""The point-mass participant of the coupler's tests, in Python, written from docs/PROTOCOL.md alone.

    /usr/bin/python3 point_masses_participant.py CONFIG --participant NAME --connect URL
                     [--crash-at LEVEL] [--freeze-at LEVEL]

The same model as tests/coupler/point_masses.hpp (the C++ stand-in): n_points point masses m on a segment, no
stiffness, the first one pushed vertically by a Ricker force; point owner, C2 = -I, M2 = diag(m), so
H2 = C2 M2^-1 C2^T = I/m. Its arithmetic is the C++ one's, operation by operation and in the same order (Python
floats are IEEE-754 doubles and math.exp is the C library's exp), so that a coupled run gives the same bits
(tests/coupler/test_coupler_run.cpp, "Python").

Its section [NAME] of the coupled configuration: mass (kg/m), and the points on a segment: x0, z0, x1, z1 (m),
n_points. From [coupling]: setup_timeout, step_timeout, heartbeat_interval, heartbeat_timeout (s) and
[coupling.security] (CurveZMQ). It writes no checkpoint: a Checkpoint request, or a restart, is refused with an
Abort that says so.

Needs Debian 12's python3-zmq and python3-msgpack (scripts/install_deps.sh) and Python >= 3.11 (tomllib): run it
with /usr/bin/python3.
"""

import argparse
import math
import os
import signal
import struct
import sys
import time

PROGRAM = "point_masses_participant.py"

try:
    import tomllib
    import msgpack
    import zmq
    from zmq.utils.monitor import recv_monitor_message
except ImportError as missing:
    sys.exit(f"{PROGRAM}: error: {missing}: this participant needs Python >= 3.11 (tomllib) with Debian's "
             f"python3-zmq and python3-msgpack (scripts/install_deps.sh); run it with /usr/bin/python3")

SCHEMA_VERSION = 5
HELLO, INTERFACE_POINTS, INTERFACE_OPERATOR, FREE_ACCELERATION, MULTIPLIERS, ENERGY_REPORT, ABORT, GOODBYE, \
    RUN_SETTINGS, CHECKPOINT, CHECKPOINT_WRITTEN, COVERAGE_QUERY, COVERAGE = range(1, 14)
TYPE_NAMES = {HELLO: "Hello", INTERFACE_POINTS: "InterfacePoints", INTERFACE_OPERATOR: "InterfaceOperator",
              FREE_ACCELERATION: "FreeAcceleration", MULTIPLIERS: "Multipliers", ENERGY_REPORT: "EnergyReport",
              ABORT: "Abort", GOODBYE: "Goodbye", RUN_SETTINGS: "RunSettings", CHECKPOINT: "Checkpoint",
              CHECKPOINT_WRITTEN: "CheckpointWritten", COVERAGE_QUERY: "CoverageQuery", COVERAGE: "Coverage"}
# Each message's fields (PROTOCOL.md section 4): every one present, no other.
FIELDS = {HELLO: {"participant", "role", "schema_version", "config_hash", "process_id"},
          RUN_SETTINGS: {"time_step", "n_steps", "energy_every", "start_level", "time_step_ratio"},
          MULTIPLIERS: {"level", "time", "n_values", "values"},
          CHECKPOINT: {"level", "stop"},
          COVERAGE: {"n_points", "covered"},
          ABORT: {"reason"}}


def type_name(tag):
    return TYPE_NAMES.get(tag, f"a message of unknown type {tag}")


class CouplingError(Exception):
    """An error this participant must tell the coupler about (Abort), then exit non-zero."""


class PeerAborted(Exception):
    """The coupler sent Abort or went away: nothing to tell it."""


class ConfigError(Exception):
    pass


# ---------------------------------------------------------------------------------------------------------------
# The model: tests/coupler/point_masses.hpp, the same operations in the same order.

class Ricker:
    """F(t) = -A [(pi fc (t - t0))^2 - 1/2] exp(-(pi fc (t - t0))^2) (common/include/cosim/common/ricker.hpp)."""

    def __init__(self, amplitude, central_frequency, delay):
        self.amplitude, self.central_frequency, self.delay = amplitude, central_frequency, delay

    def __call__(self, t):
        arg = math.pi * self.central_frequency * (t - self.delay)
        arg2 = arg * arg
        return -self.amplitude * (arg2 - 0.5) * math.exp(-arg2)


class PointMasses:
    def __init__(self, x, z, mass):
        self.x, self.z, self.mass = x, z, mass
        self.ricker = Ricker(1.0e5, 14.5, 0.08)
        self.source_work = 0.0
        self.multiplier_work = 0.0
        self.crash_at_level = -1
        self.freeze_at_level = -1

    def force(self, t):
        return -self.ricker(t)  # downward for F > 0

    def interface_operator(self):
        """H2 = C2 M2^-1 C2^T = M2^-1: diagonal triplets (row, col, value)."""
        n = 2 * len(self.x)
        return list(range(n)), list(range(n)), [1.0 / self.mass] * n

    def stable_time_step(self):
        return 1.0  # no stiffness: no limit of its own

    def set_time_step(self, dt):
        n = 2 * len(self.x)
        self.dt = dt
        self.u, self.v, self.a, self.du, self.lambda_previous = ([0.0] * n for _ in range(5))
        self.time = 0.0
        self.level = 0
        self.force_previous = self.force(0.0)
        self.a[1] = self.force_previous / self.mass

    def predict(self):
        dt, u, v, a, du = self.dt, self.u, self.v, self.a, self.du
        for i in range(len(u)):
            du[i] = dt * v[i] + 0.5 * dt * dt * a[i]
            u[i] += du[i]
            v[i] += 0.5 * dt * a[i]

    def compute_free_acceleration(self):
        a = self.a
        for i in range(len(a)):
            a[i] = 0.0
        f = self.force(self.time + self.dt)
        a[1] = f / self.mass  # vertical force on the first particle
        self.source_work += 0.5 * (self.force_previous + f) * self.du[1]
        self.force_previous = f

    def interface_acceleration(self):
        return [-ai for ai in self.a]  # C2 a~2 = -a~2

    def apply_interface_multipliers(self, lam):
        a, du, previous, mass = self.a, self.du, self.lambda_previous, self.mass
        for i in range(len(a)):
            a[i] += lam[i] / mass  # a~ - M2^-1 C2^T Lambda with C2 = -I
            self.multiplier_work += 0.5 * (previous[i] + lam[i]) * du[i]  # force +Lambda on the particles
            previous[i] = lam[i]

    def correct(self):
        dt, v, a = self.dt, self.v, self.a
        for i in range(len(v)):
            v[i] += 0.5 * dt * a[i]
        self.time += self.dt
        self.level += 1
        if self.level == self.crash_at_level:
            os.abort()  # fault injection, as the C++ stand-in's --crash-at
        if self.level == self.freeze_at_level:
            os.kill(os.getpid(), signal.SIGSTOP)

    def interface_displacement(self):
        return [-ui for ui in self.u]

    def interface_velocity(self):
        return [-vi for vi in self.v]

    def energies(self):
        kinetic = 0.0
        for vi in self.v:
            kinetic += 0.5 * self.mass * vi * vi
        return {"kinetic": kinetic, "source_work": self.source_work, "multiplier_work": self.multiplier_work}


# ---------------------------------------------------------------------------------------------------------------
# Encoding (PROTOCOL.md section 3).

def f64_blob(values):
    return struct.pack(f"<{len(values)}d", *values)


def i64_blob(values):
    return struct.pack(f"<{len(values)}q", *values)


def encode(tag, body):
    return msgpack.packb(["cosim", SCHEMA_VERSION, tag, body], use_bin_type=True)


def decode(frame):
    """Returns (tag, body) of one envelope; raises CouplingError on anything malformed."""
    try:
        envelope = msgpack.unpackb(frame, raw=False)
    except Exception as error:  # msgpack raises several types
        raise CouplingError(f"protocol error: a malformed message from 'coupler': {error}") from None
    if not (isinstance(envelope, list) and len(envelope) == 4 and envelope[0] == "cosim"):
        raise CouplingError("protocol error: a message from 'coupler' is not a cosim envelope")
    _, version, tag, body = envelope
    if version != SCHEMA_VERSION:
        raise CouplingError(f"protocol error: 'coupler' speaks schema version {version}, this participant "
                            f"{SCHEMA_VERSION}")
    if not isinstance(tag, int) or tag < 1 or not isinstance(body, dict):
        raise CouplingError("protocol error: a message from 'coupler' has a malformed type tag or body")
    if tag == ABORT:
        raise PeerAborted(f"'coupler' aborted the coupling: {body.get('reason', '')}")
    expected = FIELDS.get(tag)
    if expected is not None and set(body) != expected:
        raise CouplingError(f"protocol error: {type_name(tag)} from 'coupler' has the fields {sorted(body)}, "
                            f"expected {sorted(expected)}")
    return tag, body


def integer(body, key, tag, low=None):
    value = body[key]
    if not isinstance(value, int) or isinstance(value, bool) or (low is not None and value < low):
        raise CouplingError(f"protocol error: {type_name(tag)} from 'coupler': {key} = {value!r} is not an "
                            f"integer{'' if low is None else f' >= {low}'}")
    return value


def number(body, key, tag):
    value = body[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CouplingError(f"protocol error: {type_name(tag)} from 'coupler': {key} = {value!r} is not finite")
    return float(value)


def f64_values(body, key, count, tag):
    blob = body[key]
    if not isinstance(blob, bytes) or len(blob) != 8 * count:
        raise CouplingError(f"protocol error: {type_name(tag)} from 'coupler': {key} is not a bin of "
                            f"8 x {count} bytes")
    values = struct.unpack(f"<{count}d", blob)
    for k, value in enumerate(values):
        if not math.isfinite(value):
            raise CouplingError(f"protocol error: {type_name(tag)} from 'coupler': {key}[{k}] = {value} is not "
                                f"finite")
    return values


# ---------------------------------------------------------------------------------------------------------------
# Transport (PROTOCOL.md section 5): a DEALER whose routing id is the participant's name, one frame per message,
# heartbeats, and a socket monitor that tells a lost coupler from a slow one.

class CouplerConnection:
    def __init__(self, url, name, heartbeat_interval_ms, heartbeat_timeout_ms, curve):
        self.url, self.name = url, name
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.HEARTBEAT_IVL, heartbeat_interval_ms)
        self.socket.setsockopt(zmq.HEARTBEAT_TIMEOUT, heartbeat_timeout_ms)
        self.heartbeat_timeout_ms = heartbeat_timeout_ms
        self.socket.setsockopt(zmq.ROUTING_ID, name.encode())
        if curve is not None:
            server_public, own_secret = curve
            self.socket.curve_serverkey = server_public
            self.socket.curve_secretkey = own_secret
            self.socket.curve_publickey = zmq.curve_public(own_secret)
        self.monitor = self.socket.get_monitor_socket(
            zmq.EVENT_HANDSHAKE_SUCCEEDED | zmq.EVENT_DISCONNECTED | zmq.EVENT_HANDSHAKE_FAILED_AUTH |
            zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL)
        self.connected = False
        self.lost = None
        self.security_failures = 0
        self.socket.connect(url)

    def _drain_monitor(self):
        while self.monitor.poll(0):
            event = recv_monitor_message(self.monitor)["event"]
            if event == zmq.EVENT_HANDSHAKE_SUCCEEDED:
                self.connected = True
            elif event == zmq.EVENT_HANDSHAKE_FAILED_AUTH:
                raise PeerAborted(f"'{self.name}' was refused by the coupler at {self.url}: its CurveZMQ key is not "
                                  f"among the coupler's authorized keys")
            elif event in (zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL, zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL):
                self.security_failures += 1
            elif event == zmq.EVENT_DISCONNECTED and self.connected:
                self.connected = False
                self.lost = (f"'{self.name}' lost its connection to 'coupler' at {self.url} (connection closed, or "
                             f"no heartbeat for {self.heartbeat_timeout_ms} ms)")

    def send(self, tag, body):
        self.socket.send(encode(tag, body))

    def receive(self, timeout_ms, what):
        """The next message from the coupler as (tag, body); a timeout or a lost coupler raise."""
        deadline = time.monotonic() + timeout_ms / 1000.0
        while True:
            self._drain_monitor()
            # Messages first: the coupler's last messages are queued before its disconnection is reported.
            if self.socket.poll(0):
                return decode(self.socket.recv())
            if self.lost is not None:
                raise PeerAborted(self.lost)
            left = deadline - time.monotonic()
            if left <= 0.0:
                reason = f"'{self.name}' received nothing from 'coupler' within {timeout_ms} ms {what}"
                if not self.connected:
                    reason += f" (no connection to the coupler at {self.url} has been established"
                    if self.security_failures:
                        reason += f"; {self.security_failures} connection(s) failed the ZeroMQ security handshake"
                    reason += ")"
                raise CouplingError(reason)
            poller = zmq.Poller()
            poller.register(self.socket, zmq.POLLIN)
            poller.register(self.monitor, zmq.POLLIN)
            poller.poll(max(1, math.ceil(left * 1000.0)))

    def expect(self, tag, timeout_ms, what):
        got, body = self.receive(timeout_ms, what)
        if got != tag:
            raise CouplingError(f"expected {type_name(tag)} {what} from 'coupler', got {type_name(got)}")
        return body

    def close(self, linger_ms):
        try:
            self.socket.disable_monitor()
            self.monitor.close(linger=0)
            self.socket.close(linger=linger_ms)  # lets the last Goodbye or Abort leave
            self.context.term()
        except zmq.ZMQError:
            pass


# ---------------------------------------------------------------------------------------------------------------
# Configuration.

def config_hash(raw: bytes) -> str:
    """FNV-1a 64 of the canonical text (PROTOCOL.md section 6), over the file's bytes as they are on disk."""
    text = raw.replace(b"\r\n", b"\n").rstrip(b" \t\n")
    h = 0xcbf29ce484222325
    for byte in text:
        h = ((h ^ byte) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


def section_number(table, where, key, positive=False):
    if key not in table:
        raise ConfigError(f"[{where}] {key} is missing")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or \
            (positive and value <= 0):
        raise ConfigError(f"[{where}] {key} = {value!r} must be a {'positive' if positive else 'finite'} number")
    return float(value)


def read_key(path, secret):
    """A CurveZMQ key file of `coupler keygen`: '#' comment lines, then 40 Z85 characters."""
    if secret and os.stat(path).st_mode & 0o077:
        raise ConfigError(f"{path}: a secret key readable by group or others (chmod 600 it)")
    with open(path, encoding="ascii") as key_file:
        lines = [line.strip() for line in key_file if line.strip() and not line.startswith("#")]
    if len(lines) != 1 or len(lines[0]) != 40:
        raise ConfigError(f"{path}: not a CurveZMQ key (40 Z85 characters)")
    return lines[0].encode()


def read_configuration(config_file, name):
    with open(config_file, "rb") as f:
        raw = f.read()
    try:
        root = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"{config_file}: {error}") from None
    coupling = root.get("coupling", {})
    settings = {"config_hash": config_hash(raw)}
    # The C++ side: timeouts truncated to whole ms, heartbeats rounded (common/runtime/src/coupling_config.cpp).
    settings["setup_timeout_ms"] = int(1000.0 * coupling.get("setup_timeout", 60.0))
    settings["step_timeout_ms"] = int(1000.0 * coupling.get("step_timeout", 30.0))
    settings["heartbeat_interval_ms"] = math.floor(1000.0 * coupling.get("heartbeat_interval", 0.2) + 0.5)
    settings["heartbeat_timeout_ms"] = math.floor(1000.0 * coupling.get("heartbeat_timeout", 0.8) + 0.5)
    security = coupling.get("security", {})
    settings["curve"] = None
    if security.get("mode", "none") == "curve":
        base = os.path.dirname(os.path.abspath(config_file))
        resolve = lambda path: os.path.join(base, path)  # noqa: E731 (relative to the configuration file)
        settings["curve"] = (read_key(resolve(security["coupler_public_key"]), secret=False),
                             read_key(resolve(security["participant_secret_key"].replace("{name}", name)),
                                      secret=True))
    if name not in root or not isinstance(root[name], dict):
        raise ConfigError(f"{config_file}: no section [{name}]")
    section = root[name]
    unknown = set(section) - {"mass", "x0", "z0", "x1", "z1", "n_points"}
    if unknown:
        raise ConfigError(f"{config_file}: [{name}] has unknown keys {sorted(unknown)}")
    settings["mass"] = section_number(section, name, "mass", positive=True)
    for key in ("x0", "z0", "x1", "z1"):
        settings[key] = section_number(section, name, key)
    n = section.get("n_points")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
        raise ConfigError(f"{config_file}: [{name}] n_points = {n!r} must be an integer in [1, 100000]")
    settings["n_points"] = n
    return settings


# ---------------------------------------------------------------------------------------------------------------
# The participant's side of the exchange (PROTOCOL.md section 2).

def run(connection, model, name, settings):
    setup_ms, step_ms = settings["setup_timeout_ms"], settings["step_timeout_ms"]
    n = 2 * len(model.x)

    # Handshake: Hello, then the coupler's Hello; nothing else before it.
    connection.send(HELLO, {"participant": name, "role": "point_owner", "schema_version": SCHEMA_VERSION,
                            "config_hash": settings["config_hash"], "process_id": os.getpid()})
    hello = connection.expect(HELLO, setup_ms, "in answer to the Hello")
    if hello["role"] != "coupler" or hello["config_hash"] != settings["config_hash"]:
        raise CouplingError(f"the coupler's Hello has role {hello['role']!r} and configuration hash "
                            f"{hello['config_hash']}, this participant's hash is {settings['config_hash']}")

    # Setup: no coverage question (the masses need nothing of the SEM), the points, H2.
    connection.send(COVERAGE_QUERY, {"n_points": 0, "x": b"", "z": b""})
    coverage = connection.expect(COVERAGE, setup_ms, "during setup")
    if coverage["n_points"] != 0 or coverage["covered"] != b"":
        raise CouplingError("the Coverage answer is not empty; this participant asked about no point")
    connection.send(INTERFACE_POINTS, {"dimension": 2, "n_points": len(model.x), "x": f64_blob(model.x),
                                       "z": f64_blob(model.z)})
    rows, cols, values = model.interface_operator()
    connection.send(INTERFACE_OPERATOR, {
        "n_rows": n, "n_entries": len(values), "rows": i64_blob(rows), "cols": i64_blob(cols),
        "values": f64_blob(values), "n_inner": 0, "n_factor_entries": 0, "factor_rows": b"", "factor_cols": b"",
        "factor_values": b"", "inner": b"", "stable_dt": model.stable_time_step(),
        "coarse_stable_dt": 0.0, "n_material_points": 0, "density": b"", "lambda": b"", "mu": b"", "material_origin": ""})
    run_settings = connection.expect(RUN_SETTINGS, setup_ms, "during setup")
    dt = number(run_settings, "time_step", RUN_SETTINGS)
    n_steps = integer(run_settings, "n_steps", RUN_SETTINGS, 1)
    energy_every = integer(run_settings, "energy_every", RUN_SETTINGS, 0)
    start_level = integer(run_settings, "start_level", RUN_SETTINGS, 0)
    ratio = integer(run_settings, "time_step_ratio", RUN_SETTINGS, 1)
    if ratio != 1:
        raise CouplingError(f"the coupler asks this participant ({PROGRAM}) to take one step every {ratio} levels, "
                            "but it steps at every level (it sent coarse_stable_dt = 0)")
    if dt <= 0.0:
        raise CouplingError(f"protocol error: RunSettings from 'coupler': time_step = {dt} is not positive")
    if start_level != 0:
        raise CouplingError(f"the coupler resumes the run after level {start_level}, but this participant "
                            f"({PROGRAM}) writes no checkpoints and cannot restart")
    model.set_time_step(dt)

    def exchange(level):
        connection.send(FREE_ACCELERATION, {"level": level, "time": level * dt, "n_values": n,
                                            "values": f64_blob(model.interface_acceleration())})
        tag, body = connection.receive(step_ms, f"for level {level}")
        if tag == CHECKPOINT:
            raise CouplingError(f"the coupler asks for a checkpoint of level {body['level']}, but this participant "
                                f"({PROGRAM}) cannot write checkpoints: run without [coupling] checkpoint_every "
                                f"and checkpoint_minutes, and do not interrupt the run")
        if tag != MULTIPLIERS:
            raise CouplingError(f"expected Multipliers for level {level} from 'coupler', got {type_name(tag)}")
        received = integer(body, "level", MULTIPLIERS)
        if received != level:
            raise CouplingError(f"protocol error: Multipliers: level {received} arrived while level {level} was "
                                f"expected")
        if integer(body, "n_values", MULTIPLIERS) != n:
            raise CouplingError(f"protocol error: Multipliers from 'coupler' has n_values = {body['n_values']}, "
                                f"expected {n}")
        number(body, "time", MULTIPLIERS)
        model.apply_interface_multipliers(f64_values(body, "values", n, MULTIPLIERS))

    def finish_level(level):
        if energy_every > 0 and (level == 0 or level % energy_every == 0 or level == n_steps):
            connection.send(ENERGY_REPORT, {"level": level, "time": level * dt, "energies": model.energies(),
                                            "n_values": n,
                                            "interface_displacement": f64_blob(model.interface_displacement()),
                                            "n_velocity_values": n,
                                            "interface_velocity": f64_blob(model.interface_velocity())})

    exchange(0)  # level 0: the initial accelerations
    finish_level(0)
    for level in range(1, n_steps + 1):
        model.predict()
        model.compute_free_acceleration()
        exchange(level)
        model.correct()
        finish_level(level)
    connection.send(GOODBYE, {})


def main():
    parser = argparse.ArgumentParser(prog=PROGRAM, description="Point masses glued to the coupled interface, in "
                                     "Python: a stand-in participant for the coupler's tests.")
    parser.add_argument("config", metavar="CONFIG", help="coupled configuration")
    parser.add_argument("--participant", required=True, metavar="NAME", help="participant name (its section [NAME])")
    parser.add_argument("--connect", required=True, metavar="URL", help="coupler URL")
    parser.add_argument("--crash-at", type=int, default=-1, metavar="LEVEL", help="abort() after this time level")
    parser.add_argument("--freeze-at", type=int, default=-1, metavar="LEVEL",
                        help="stop itself (SIGSTOP) after this time level")
    args = parser.parse_args()
    name = args.participant
    try:
        settings = read_configuration(args.config, name)
    except (OSError, ConfigError, KeyError) as error:
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        return 1
    x, z = [], []
    n = settings["n_points"]
    x0, z0, x1, z1 = settings["x0"], settings["z0"], settings["x1"], settings["z1"]
    for i in range(n):
        s = float(i) / float(n - 1) if n > 1 else 0.0
        x.append(x0 + s * (x1 - x0))
        z.append(z0 + s * (z1 - z0))
    model = PointMasses(x, z, settings["mass"])
    model.crash_at_level, model.freeze_at_level = args.crash_at, args.freeze_at
    try:
        connection = CouplerConnection(args.connect, name, settings["heartbeat_interval_ms"],
                                       settings["heartbeat_timeout_ms"], settings["curve"])
    except zmq.ZMQError as error:
        print(f"{PROGRAM}: error: '{name}' cannot connect to {args.connect}: {error}", file=sys.stderr)
        return 1
    try:
        run(connection, model, name, settings)
    except PeerAborted as error:  # nothing to tell the coupler
        print(f"{PROGRAM}: error: {error}", file=sys.stderr)
        connection.close(0)
        return 1
    except Exception as error:  # CouplingError, or a bug here: tell the coupler, then stop
        reason = f"{name}: {error}"
        try:
            connection.send(ABORT, {"reason": reason})
        except zmq.ZMQError:
            pass
        print(f"{PROGRAM}: error: {reason}", file=sys.stderr)
        connection.close(500)
        return 1
    connection.close(500)
    return 0


if __name__ == "__main__":
    sys.exit(main())
