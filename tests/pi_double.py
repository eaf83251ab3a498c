"""A test double of a PI digital controller, at the lowest layer of pipython only.

pipython's ``GCSDevice`` talks to a controller through a gateway: by default
``GCSDll``, the wrapper of PI's native GCS library, which sends GCS command strings and
reads the answers. :func:`install` replaces that one class (where
``GCSBaseDevice`` builds its gateway) by :class:`SimGCSDll`, a gateway whose other end
is :class:`SimController`: a GCS 2 firmware that interprets the command strings the
real ``GCSDevice`` / ``GCSMessages`` / ``pitools`` send (``WAV PNT``, ``WSL``, ``WGC``,
``WTR``, ``RTR``, ``DRC``, ``WGO``, ``DRL?``, ``DRR?``, ``ERR?`` ...), answers in GCS
syntax and keeps the error state ``ERR?`` reports. Everything above it is the installed
pipython: its classes, constants, parsing and ``GCSError``. A command the firmware does
not know answers error 2 (unknown command), so a driver using one fails.

The physics of a trial is the simulated rig's (:class:`ilcrun.drivers.kernel.Chain`,
:func:`open_loop` / :func:`closed_loop`), from a sim rig profile: with the servo off
the wave is the output voltage (the chain's DAC volts); with it on the wave is the
target position in um and the controller's servo is the sim profile's ``feedback``
closed on target - measurement. The recorder holds the applied output (option 7), the
target (option 1) and the actual position in um (option 2). The noise of the k-th
trial comes from ``iteration_rng(seed, k)``, as the simulator's of iteration k.

Faults for tests: ``hang_at`` (the generator never finishes), ``short_at`` (the
recorder sends too few samples), ``error_at`` (a controller error on WGO),
``interrupt_at`` (``interrupts`` SIGINTs during the wait, like Ctrl-C); each a trial number (0 = the
first trial the controller plays).
"""

from __future__ import annotations

import copy
import os
import signal
from dataclasses import replace

import numpy as np

from ilcrun.drivers import iteration_rng
from ilcrun.drivers.kernel import Chain, closed_loop, open_loop

from pipython import gcserror
from pipython.pidevice.interfaces.pigateway import PIGateway

#: address -> SimController: the controllers "plugged in"
CONTROLLERS: dict = {}


class SimController:
    """A GCS 2 controller with one axis, a wave generator and a data recorder (see the module doc)."""

    def __init__(self, sim_profile: dict, *, seed: int = 0, name: str = "E-727", serial: str = "0123456789",
                 axis: str = "1", servo_cycle_s: float = 5e-5, noise: bool = True):
        self.chain = Chain.from_profile(sim_profile)
        if not noise:
            self.chain = replace(self.chain, noise_rms=0.0)
        fb = sim_profile.get("feedback")
        self.servo_law = None if not fb else (np.asarray(fb["b"], float), np.asarray(fb["a"], float))
        self.seed, self.name, self.serial, self.axis = int(seed), name, serial, axis
        self.servo_cycle_s = servo_cycle_s
        self.error = 0
        self.svo = False
        self.tables: dict = {}
        self.wsl: dict = {}
        self.wgc: dict = {}
        self.wtr: dict = {}
        self.rtr = 1
        self.drc: dict = {}
        self.records: dict = {}
        self.recorded = 0
        self.output = 0.0
        self.trials = 0
        self.running = False
        self.log: list = []
        self.unknown: list = []                   # commands this firmware does not know (error 2)
        self.hang_at = self.short_at = self.error_at = self.interrupt_at = None
        self.interrupts = 2
        self._interrupted = None
        self.error_code = gcserror.E505_PI_CNTR_SENSOR_SIGNAL_INVALID if hasattr(
            gcserror, "E505_PI_CNTR_SENSOR_SIGNAL_INVALID") else 505

    # -- GCS ------------------------------------------------------------------------------------

    def command(self, line: str) -> str | None:
        """Execute one GCS line; return the answer (None for a set command)."""
        self.log.append(line)
        if line == "ERR?":
            err, self.error = self.error, 0
            return f"{err}\n"
        if line == "*IDN?":
            return f"(c)2026 Physik Instrumente (PI) GmbH & Co. KG, {self.name}, {self.serial}, 1.0.0\n"
        if line == "CSV?":
            return "2.0\n"
        if line == "SAI?":
            return f"{self.axis}\n"
        if line == chr(9):
            return f"{int(self.running):x}\n"
        head, _, rest = line.partition(" ")
        args = rest.split()
        handler = getattr(self, "_" + head.replace("?", "_q").replace("*", ""), None)
        if handler is None:
            self.unknown.append(line)
            self.error = gcserror.PI_CNTR_UNKNOWN_COMMAND_2 if hasattr(gcserror, "PI_CNTR_UNKNOWN_COMMAND_2") else 2
            return None
        try:
            return handler(args)
        except (ValueError, IndexError, KeyError):
            self.error = 1                         # parameter syntax error
            return None

    def _pairs(self, args):
        return list(zip(args[0::2], args[1::2]))

    def _SVO(self, args):
        for ax, v in self._pairs(args):
            self._axis(ax)
            self.svo = v == "1"

    def _SVO_q(self, args):
        return f"{self.axis}={int(self.svo)}\n"

    def _axis(self, ax):
        if ax != self.axis:
            raise KeyError(ax)

    def _SVA(self, args):
        for ax, v in self._pairs(args):
            self._axis(ax)
            self.output = float(v)

    _MOV = _SVA

    def _WGO(self, args):
        for g, mode in self._pairs(args):
            if mode == "0":
                self.running = False
                continue
            k = self.trials
            self.trials += 1
            if self.error_at == k:
                self.error = self.error_code
                return None
            self._play(int(g), k)

    def _WSL(self, args):
        for g, t in self._pairs(args):
            self.wsl[int(g)] = int(t)

    def _WGC(self, args):
        for g, c in self._pairs(args):
            self.wgc[int(g)] = int(c)

    def _WTR(self, args):
        g, rate, interp = args
        self.wtr[int(g)] = (int(rate), int(interp))

    def _RTR(self, args):
        self.rtr = int(args[0])

    def _DRC(self, args):
        for t, src, opt in zip(args[0::3], args[1::3], args[2::3]):
            self._axis(src)
            self.drc[int(t)] = int(opt)

    def _WAV(self, args):
        table, append, kind, first, n = int(args[0]), args[1], args[2], int(args[3]), int(args[4])
        if kind != "PNT":
            raise ValueError(kind)
        pts = [float(v) for v in args[5:]]
        if len(pts) != n:
            raise ValueError("point count")
        if append == "X":
            self.tables[table] = pts
        elif append == "&":
            if len(self.tables.get(table, [])) != first - 1:
                raise ValueError("append offset")
            self.tables[table] = self.tables[table] + pts
        else:
            raise ValueError(append)

    def _DRL_q(self, args):
        if self.interrupt_at == self.trials - 1 and self.interrupt_at != self._interrupted:
            self._interrupted = self.interrupt_at
            for _ in range(self.interrupts):      # Ctrl-C while the host waits for the trial
                os.kill(os.getpid(), signal.SIGINT)
        n = 0 if self.hang_at == self.trials - 1 else self.recorded
        return "".join(f"{t}={n}" + (" \n" if i < len(args) - 1 else "\n") for i, t in enumerate(args))

    def _DRR_q(self, args):
        offset, n, tables = int(args[0]), int(args[1]), [int(t) for t in args[2:]]
        cols = [self.records[self.drc[t]][offset - 1:offset - 1 + n] for t in tables]
        m = min(len(c) for c in cols)
        if self.short_at == self.trials - 1:
            m = max(m - 5, 0)
        head = ["# REM E-727", "# VERSION = 1", "# TYPE = 1", "# SEPARATOR = 32", f"# DIM = {len(tables)}",
                f"# SAMPLE_TIME = {self.servo_cycle_s * self.rtr:.9g}", f"# NDATA = {m}"]
        head += [f"# NAME{i} = option {self.drc[t]}" for i, t in enumerate(tables)] + ["# END_HEADER"]
        rows = [" ".join(f"{c[j]:.12g}" for c in cols) for j in range(m)]
        lines = head + rows
        return " \n".join(lines) + "\n"

    # -- physics --------------------------------------------------------------------------------

    def _play(self, g: int, k: int):
        """Play the wave table of generator ``g`` once, sample by sample through the chain."""
        wave = np.asarray(self.tables[self.wsl[g]], float)
        c = self.chain
        noise = c.noise_rms * iteration_rng(self.seed, k).standard_normal(wave.size)
        if self.svo:
            r = c.sensor_offset + c.sensor_gain * wave
            y, u, _, _ = closed_loop(c, np.zeros_like(wave), r, noise, *self.servo_law)
        else:
            y, u, _, _ = open_loop(c, wave, noise)
        x_um = (y - c.sensor_offset) / c.sensor_gain
        self.records = {1: wave, 2: x_um, 7: u}
        self.recorded = wave.size


class SimGCSDll(PIGateway):
    """pipython's ``GCSDll`` gateway, with a :class:`SimController` at its other end."""

    def __init__(self, devname="", dllname=""):
        self._timeout = 7000
        self._ctrl = None
        self._answer = ""
        self._ifdescription = ""

    def __str__(self):
        return "SimGCSDll()"

    @property
    def timeout(self):
        return self._timeout

    def settimeout(self, value):
        self._timeout = value

    @property
    def connected(self):
        return self._ctrl is not None

    @property
    def connectionid(self):
        return 0 if self._ctrl is not None else -1

    dcid = -1
    dllpath = "<simulated GCS library>"

    def _connect(self, key, description):
        from pipython import GCSError

        if key not in CONTROLLERS:
            raise GCSError(gcserror.COM_USB_DEVICE_NOT_FOUND__65 if key[0] == "usb" else gcserror.CONNECTION_FAILED__6)
        self._ctrl = CONTROLLERS[key]
        self._ifdescription = description
        self.call_connection_status_changed_callback(self)

    def ConnectUSB(self, serialnum):
        self._connect(("usb", str(serialnum)), f"USB {serialnum}")

    def ConnectTCPIP(self, ipaddress, ipport=50000):
        self._connect(("tcpip", str(ipaddress), int(ipport)), f"TCPIP {ipaddress}:{ipport}")

    def ConnectRS232(self, comport, baudrate):
        self._connect(("rs232", str(comport)), f"RS-232 port {comport}, {baudrate} Baud")

    def EnumerateUSB(self, mask=""):
        return [f"PI {c.name} SN {c.serial}" for k, c in CONTROLLERS.items() if k[0] == "usb"]

    def send(self, msg):
        if self._ctrl is None:
            from pipython import GCSError

            raise GCSError(gcserror.COM_NOT_CONNECTED__9 if hasattr(gcserror, "COM_NOT_CONNECTED__9") else -9)
        for line in msg.split("\n"):
            if line:
                ans = self._ctrl.command(line)
                if ans:
                    self._answer += ans

    def read(self):
        ans, self._answer = self._answer, ""
        return ans

    def flush(self):
        self._answer = ""

    def IsConnected(self):
        return self.connected

    def GetInterfaceDescription(self):
        return self._ifdescription

    def CloseConnection(self):
        self._ctrl = None

    def close(self):
        self._ctrl = None

    def unload(self):
        self._ctrl = None


def e727_rig(feng_profile: dict) -> dict:
    """The simulated Feng 2017 axis as the E-727 of ``drivers/feng2017-p561-e727.yaml`` sees it: the
    controller's output is the piezo voltage about 50 V (20 bits over +-50 V, no separate
    amplifier) and its sensor read-out the position in um (20 bits over +-50 um); the stage,
    its hysteresis and unmodelled mode and the 2 nm sensor noise are the simulated rig's."""
    p = copy.deepcopy(feng_profile)
    p["dac"] = {"bits": 20, "range_v": [-50.0, 50.0]}
    p["amplifier"] = {"gain": 1.0, "limits_v": [-50.0, 50.0]}
    p["sensor"] = {"gain_v_per_um": 1.0, "offset_v": 0.0, "noise_v_rms": 0.002}
    p["adc"] = {"bits": 20, "range_v": [-50.0, 50.0]}
    p["limits"] = {"command_v": [-50.0, 50.0], "slew_v_per_s": None}
    return p


def install(monkeypatch, controller: SimController, key=("usb", "0123456789")) -> SimController:
    """Plug ``controller`` in at ``key`` and make pipython's GCSDevice use :class:`SimGCSDll`."""
    from pipython.pidevice.common import gcsbasedevice

    monkeypatch.setattr(gcsbasedevice, "GCSDll", SimGCSDll)
    monkeypatch.setitem(CONTROLLERS, key, controller)
    return controller
