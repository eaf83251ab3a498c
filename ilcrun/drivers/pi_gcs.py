"""The ``pi`` driver: a PI digital piezo controller (E-709 / E-727 / E-712 class) through PIPython.

``pip install "ilcrun[pi]"`` installs PI's own Python package, ``pipython``; it talks to
the controller through PI's GCS library (``libpi_pi_gcs2.so`` / ``PI_GCS2_DLL.dll``, from
PI's software CD). Neither is imported before the driver is opened or probed, so
checking a config needs neither.

The controller plays the trial itself, on its own servo clock:

1. the command record is written to a wave table (``WAV ... PNT``, in bunches:
   :func:`pipython.pitools.writewavepoints`) and the table connected to the axis' wave
   generator (``WSL``);
2. the wave table rate (``WTR``) and the data-recorder rate (``RTR``) are the rig's
   sample period in servo cycles, ``servo_rate / fs_hz`` (an integer: the profile is
   refused otherwise);
3. the data recorder (``DRC``) records the applied command (piezo voltage, record
   option 7, with the servo off; the commanded position, option 1, with it on) and
   the measurement (actual position, option 2);
4. the generator runs one cycle (``WGC 1``, ``WGO 1``, which also starts the
   recording), the driver waits for the recorder (``DRL?``) within a timeout set by
   the trial length, and reads the records back (``DRR?``).

The controller's servo may be on: it is the rig's feedback, declared in the profile
(``servo: true``); the wave then is the axis' target in its position units, and the
learning law sees the closed servo loop (the profile's ``model``). With ``servo:
false`` the wave is the piezo voltage. Either way the driver closes no law of its own
(``can_feedback`` is False: the runner refuses laws that need one).

Errors: a GCS error (from the controller or the GCS library) ends the trial as one
line naming the error number, e.g. ``PI controller: GCS error 73 (...)``; so does a
trial that times out or returns too few samples. The generator is stopped and the
output set to the profile's ``safe_output`` at the end of every trial, on Ctrl-C, on
an error and when the driver closes.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ilcrun.config.schema import Field, Optional, Section, Tagged
from ilcrun.drivers.base import Driver, DriverInfo, Task, Trial
from ilcrun.drivers.profile import MAX_FS_HZ, TF_SCHEMA, _check_closed_loop, _check_tf
from ilcrun.errors import DriverFault, EnvironmentProblem, one_line

CONNECTION_SCHEMA = Tagged("interface", {
    "usb": Section({
        "serial": Field("str", doc="the controller's serial number (or a description EnumerateUSB lists)"),
    }, doc="USB"),
    "tcpip": Section({
        "host": Field("str", doc="IP address or host name of the controller"),
        "port": Field("int", 50000, "TCP port (PI controllers listen on 50000)", min=1, max=65535),
    }, doc="TCP/IP (Ethernet)"),
    "rs232": Section({
        "port": Field("str", doc="serial port: 'COM3' / '3' on Windows, '/dev/ttyUSB0' on Linux"),
        "baud": Field("int", 115200, "baud rate", min=300, max=2_000_000),
    }, doc="RS-232"),
}, doc="how the host reaches the controller: {interface: usb, serial} | {interface: tcpip, host, port} | "
       "{interface: rs232, port, baud}")

PROFILE_SCHEMA = Section({
    "name": Field("str", doc="profile name"),
    "description": Field("str", "", "what real setup this is"),
    "driver": Field("str", "pi", "driver that runs this profile"),
    "fs_hz": Field("float", doc="the rig's sample rate in Hz: servo rate / fs_hz must be an integer (the wave "
                   "table and data-recorder rate)", min=0, exclusive_min=True, max=MAX_FS_HZ),
    "controller": Field("str", "E-727", "controller model (selects PI's GCS library), e.g. E-709, E-727, E-712"),
    "connection": CONNECTION_SCHEMA,
    "servo_cycle_s": Field("float", 5e-5, "the controller's servo cycle in s (E-727: 50 us; read it with "
                           "'SPA? 1 0x0E000200')", min=1e-7, max=1.0),
    "axis": Field("str", "1", "the axis the wave generator drives"),
    "wave_generator": Field("int", 1, "wave generator connected to the axis", min=1, max=64),
    "wave_table": Field("int", 1, "wave table holding the command", min=1, max=256),
    "wave_bunch": Field("int", 100, "wave points per WAV command (controller-specific)", min=1, max=10_000),
    "record_tables": Field("floats", [1, 2], "data-recorder tables for [applied command, measurement]",
                           length=2, min=1, max=64),
    "record_options": Section({
        "applied": Field("int", None, "record option of the applied command (default: 7 piezo voltage with the "
                         "servo off, 1 commanded position with it on)", nullable=True, min=0, max=1000),
        "measured": Field("int", 2, "record option of the measurement (2: actual position of the axis)",
                          min=0, max=1000),
    }),
    "servo": Field("bool", False, "the controller's servo on during trials (the rig's feedback; the wave is then "
                   "the target position)"),
    "safe_output": Field("float", 0.0, "command the axis is set to after every trial, on errors and on close "
                         "(piezo V with the servo off, target with it on)", min=-1e4, max=1e4),
    "timeout_s": Field("float", 5.0, "how much longer than the trial a trial may take before it fails", min=0,
                       max=3600),
    "sensor": Section({
        "units": Field("str", "um", "units of the measurement as reported (um: the recorder's position)"),
        "gain_v_per_um": Field("float", 1.0, "measurement units per um: 1 when the recorder reports um "
                               "(record option 2)", min=-1e6, max=1e6),
        "offset_v": Field("float", 0.0, "measurement at 0 um", min=-1e4, max=1e4),
        "noise_v_rms": Field("float", None, "RMS measurement noise in measurement units (null: unknown)",
                             nullable=True, min=0, max=1e4),
    }),
    "stroke_um": Field("floats", None, "travel [low, high] in um a reference must stay within", nullable=True,
                       length=2, min=-1e6, max=1e6),
    "limits": Section({
        "command_v": Field("floats", doc="allowed command range [low, high] (piezo V, or target with the servo "
                           "on)", length=2, min=-1e4, max=1e4),
        "slew_v_per_s": Field("float", None, "largest command rate per second", nullable=True, min=0,
                              exclusive_min=True, max=1e12),
        "quantum_v": Field("float", 0.0, "resolution of the controller's output (one DAC step)", min=0, max=1e3),
    }),
    "model": Optional(Section({
        "description": Field("str", "", "how it was identified"),
        "plant": TF_SCHEMA,
        "feedback": Optional(TF_SCHEMA, doc="a feedback the model-based laws assume around the plant, or null"),
    }), doc="what was identified, for model-based laws: {description, plant: {b, a}, feedback: {b, a} or null}, "
            "in z^-1, command -> measurement (with the servo on: the closed servo loop)"),
}, doc="a PI GCS controller rig profile")


def _quiet(pipython):
    """pipython logs GCS errors to stderr itself; the driver reports each as its one line, so
    pipython's own log is kept to CRITICAL."""
    pipython.PILogger.setLevel(pipython.CRITICAL)


def _gcs_line(exc) -> str:
    """One line for a pipython GCSError, with the error number."""
    return f"GCS error {exc.val} ({one_line(str(exc))})"


class PIController(Driver):
    """A PI digital piezo controller's wave generator and data recorder (see the module doc)."""

    name = "pi"
    PROFILE_SCHEMA = PROFILE_SCHEMA
    can_feedback = False      # the servo is on the controller; no law is closed by the host
    simulated = False

    # -- profile ---------------------------------------------------------------------------------

    @classmethod
    def check_profile(cls, prof: dict, ctx) -> dict:
        with ctx.collecting():
            lo, hi = prof["limits"]["command_v"]
            if not hi > lo:
                ctx.report(ctx.error(("limits", "command_v"), f"high must exceed low, got [{lo:g}, {hi:g}]"))
            if prof["sensor"]["gain_v_per_um"] == 0:
                ctx.report(ctx.error(("sensor", "gain_v_per_um"), "must be non-zero"))
            ratio = 1.0 / (prof["fs_hz"] * prof["servo_cycle_s"])
            if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
                ctx.report(ctx.error(("fs_hz",), f"must divide the servo rate {1 / prof['servo_cycle_s']:g} Hz "
                                     f"(servo_cycle_s) into a whole number of cycles per sample, got "
                                     f"{ratio:.6g}"))
            if not lo <= prof["safe_output"] <= hi:
                ctx.report(ctx.error(("safe_output",), f"must lie within limits.command_v [{lo:g}, {hi:g}]"))
            stroke = prof["stroke_um"]
            if stroke is not None and not stroke[1] > stroke[0]:
                ctx.report(ctx.error(("stroke_um",), "high must exceed low"))
            if any(t != int(t) for t in prof["record_tables"]):
                ctx.report(ctx.error(("record_tables",), "table numbers are whole numbers"))
            elif prof["record_tables"][0] == prof["record_tables"][1]:
                ctx.report(ctx.error(("record_tables",), "needs two different tables"))
            model = prof["model"]
            if model is not None:
                with ctx.attempt():
                    _check_tf(model["plant"], ("model", "plant"), ctx, "model.plant")
                if model["feedback"] is not None:
                    with ctx.attempt():
                        _check_tf(model["feedback"], ("model", "feedback"), ctx, "model.feedback")
                        _check_closed_loop(model["plant"], model["feedback"], ("model", "feedback"), ctx)
        prof["record_tables"] = [int(t) for t in prof["record_tables"]]
        if prof["record_options"]["applied"] is None:
            prof["record_options"]["applied"] = 1 if prof["servo"] else 7
        return prof

    @classmethod
    def describe(cls, profile: dict) -> DriverInfo:
        """The standard info; command resolution ``limits.quantum_v``, positions the profile's stroke."""
        stroke = profile.get("stroke_um")
        return replace(super().describe(profile), sensor_units=profile["sensor"]["units"], command_quantum_v=float(profile["limits"]["quantum_v"]),
                       position_range_um=(-math.inf, math.inf) if stroke is None else
                       (float(stroke[0]), float(stroke[1])))

    @property
    def rate(self) -> int:
        """Servo cycles per sample: the wave table rate and the data-recorder rate."""
        return int(round(1.0 / (self.profile["fs_hz"] * self.profile["servo_cycle_s"])))

    # -- probe -----------------------------------------------------------------------------------

    @classmethod
    def probe(cls) -> list[str]:
        """Lines for ``ilcrun drivers --probe``: the PI controllers the GCS library finds on USB,
        or one line saying what is missing (pipython, or PI's GCS library)."""
        try:
            import pipython
        except ImportError:
            return ["pi: pipython is not installed (pip install \"ilcrun[pi]\")"]
        _quiet(pipython)
        try:
            with pipython.GCSDevice() as dev:
                found = list(dev.EnumerateUSB())
        except (OSError, NotImplementedError) as exc:
            return [f"pi: pipython {pipython.__version__}, but PI's GCS library is missing ({one_line(str(exc))})"]
        except pipython.GCSError as exc:
            return [f"pi: pipython {pipython.__version__}: {_gcs_line(exc)}"]
        if not found:
            return [f"pi: pipython {pipython.__version__}, no PI controller on USB"]
        return [f"pi: {one_line(str(d))}" for d in found]

    # -- open / close ----------------------------------------------------------------------------

    def __init__(self, profile: dict):
        super().__init__(profile)
        self.dev = None

    def _where(self) -> str:
        c = self.profile["connection"]
        return {"usb": lambda: f"USB {c['serial']}", "tcpip": lambda: f"TCP/IP {c['host']}:{c['port']}",
                "rs232": lambda: f"RS-232 {c['port']}"}[c["interface"]]()

    def open(self):
        try:
            import pipython
        except ImportError:
            raise EnvironmentProblem("driver 'pi' needs pipython: pip install \"ilcrun[pi]\"") from None
        self._gcs_error = pipython.GCSError
        _quiet(pipython)
        p, c = self.profile, self.profile["connection"]
        try:
            dev = pipython.GCSDevice(p["controller"])
        except (OSError, NotImplementedError) as exc:
            raise EnvironmentProblem(f"PI's GCS library is missing: {one_line(str(exc))}") from None
        try:
            if c["interface"] == "usb":
                dev.ConnectUSB(c["serial"])
            elif c["interface"] == "tcpip":
                dev.ConnectTCPIP(c["host"], c["port"])
            else:
                dev.ConnectRS232(c["port"], c["baud"])
        except (OSError, NotImplementedError) as exc:
            raise EnvironmentProblem(f"PI's GCS library is missing: {one_line(str(exc))}") from None
        except pipython.GCSError as exc:
            raise EnvironmentProblem(f"no PI controller at {self._where()}: {_gcs_line(exc)}") from None
        self.dev = dev
        try:
            axis = p["axis"]
            if axis not in dev.axes:
                raise EnvironmentProblem(f"the PI controller at {self._where()} has no axis '{axis}' "
                                         f"(axes: {', '.join(dev.axes)})")
            dev.SVO(axis, bool(p["servo"]))
            g = p["wave_generator"]
            dev.WGO(g, 0)
            dev.WTR(g, self.rate, 0)              # one table point per sample, no interpolation
            dev.RTR(self.rate)
            t_u, t_y = p["record_tables"]
            ro = p["record_options"]
            dev.DRC([t_u, t_y], [axis, axis], [ro["applied"], ro["measured"]])
        except pipython.GCSError as exc:
            self.close()
            raise EnvironmentProblem(f"PI controller at {self._where()}: setup failed: {_gcs_line(exc)}") from None
        except BaseException:
            self.close()
            raise

    def _safe(self):
        """Stop the generator and put the axis at the safe output (errors here are not raised:
        this runs on the way out)."""
        dev, p = self.dev, self.profile
        if dev is None:
            return
        for step in (lambda: dev.WGO(p["wave_generator"], 0),
                     lambda: (dev.MOV if p["servo"] else dev.SVA)(p["axis"], float(p["safe_output"]))):
            try:
                step()
            except Exception:  # noqa: BLE001 - the rig is being made safe; the first error is reported
                pass

    def close(self):
        if self.dev is None:
            return
        self._safe()
        try:
            self.dev.CloseConnection()
        except Exception:  # noqa: BLE001
            pass
        self.dev = None

    # -- the trial -------------------------------------------------------------------------------

    def trial(self, command, task: Task, *, feedback=None, channels=None) -> Trial:
        from pipython import pitools

        p, dev = self.profile, self.dev
        u = np.asarray(command, dtype=float)
        n = u.size
        g, table = p["wave_generator"], p["wave_table"]
        tables = p["record_tables"]
        try:
            try:
                pitools.writewavepoints(dev, table, [float(v) for v in u], p["wave_bunch"])
                dev.WSL(g, table)
                dev.WGC(g, 1)
                dev.WGO(g, 1)                     # start now; starts the data recorder too
                self._wait(tables, n)
                dev.qDRR(tables, 1, n)
                deadline = time.monotonic() + self.profile["timeout_s"] + 1.0
                while dev.bufstate is not True:
                    if time.monotonic() > deadline:
                        raise DriverFault(f"PI controller: reading the data recorder timed out ({n} samples)")
                    time.sleep(0.001)
                data = dev.bufdata
            finally:
                self._safe()
        except self._gcs_error as exc:
            raise DriverFault(f"PI controller at {self._where()}: {_gcs_line(exc)}") from None
        if len(data) != 2 or any(len(col) != n for col in data):
            got = min((len(col) for col in data), default=0)
            raise DriverFault(f"PI controller at {self._where()}: the data recorder returned {got} of {n} samples")
        u_applied = np.asarray(data[0], dtype=float)
        x = np.asarray(data[1], dtype=float)
        return Trial(u=u_applied, y=x * self.info.sensor_gain_per_um + self.info.sensor_offset)

    def _wait(self, tables, n: int):
        """Wait until the recorder holds ``n`` samples in ``tables``: at most the trial length plus
        ``timeout_s``."""
        limit = n / self.profile["fs_hz"] + self.profile["timeout_s"]
        deadline = time.monotonic() + limit
        poll = min(0.05, max(0.001, n / self.profile["fs_hz"] / 20))
        while True:
            done = self.dev.qDRL(tables)
            if min(done.values()) >= n:
                return
            if time.monotonic() > deadline:
                raise DriverFault(f"PI controller at {self._where()}: trial timed out after {limit:.3g} s "
                                  f"({min(done.values())} of {n} samples recorded)")
            time.sleep(poll)
