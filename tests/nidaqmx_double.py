"""A test double of the NI-DAQmx runtime, below NI's real ``nidaqmx`` package.

Only the lowest layer is replaced: ``nidaqmx.utils._select_interpreter`` returns a
:class:`CardDouble`, a subclass of nidaqmx's own ``BaseInterpreter`` (the class the
C-library interpreter implements). Everything above it - ``nidaqmx.Task``, its channel
collections, timing and trigger objects, the stream readers and writers, the constants
and the exception classes - is the installed package's code. Every ``BaseInterpreter``
method the double does not model raises :class:`NotModelled`, so a driver that calls
something the card does not do here fails its test, and one that uses an attribute
nidaqmx does not have fails with nidaqmx's own AttributeError.

Behind the card sits the simulated rig's physics (:class:`ilcrun.drivers.kernel.Chain`
of a simulated rig profile): AO volts -> DAC -> amplifier -> plant -> sensor -> ADC.
A buffered finite trial runs :func:`ilcrun.drivers.kernel.open_loop`; a hardware-timed
single-point trial steps the same chain one sample per read/write pair.

``faults`` inject what real cards do: ``{"kind": ..., "trial": k, "sample": m}`` with kind
``timeout`` (the read times out, -200284), ``short`` (fewer samples than asked),
``underflow`` (the AO generation fails, -200621), ``missing`` (the device is not there,
-200220, from the first channel created at or after trial k: unplugged), ``late`` (single point: sample m is late,
DAQmx warning 209802), ``late_error`` (-209800 as an error), ``interrupt`` (a KeyboardInterrupt at sample
m: a second Ctrl-C), ``sigint`` (SIGINT to this process at sample m: a first Ctrl-C).
"""

from __future__ import annotations

import abc
import contextlib
import os
import signal
import time
import warnings

import numpy as np
from scipy.signal import lfilter

import nidaqmx
import nidaqmx.utils
from nidaqmx._base_interpreter import BaseInterpreter
from nidaqmx.constants import AcquisitionType
from nidaqmx.errors import DaqError, DaqReadError, DaqWarning, DaqWriteError

from ilcrun.drivers.kernel import Chain, open_loop, quantize

_NAME = 0x1276      # DAQmx_Task_Name


class NotModelled(AssertionError):
    """A DAQmx call the double does not model (the driver should not need it)."""


class _TaskState:
    def __init__(self, name):
        self.name = name
        self.ai = []            # physical channels
        self.ao = []
        self.rate = None
        self.source = ""
        self.mode = None
        self.n = 0
        self.data = None        # AO buffer
        self.running = False
        self.y = None           # AI buffer of a finite trial
        self.pos = 0


class CardDouble(BaseInterpreter):
    """One DAQ card ``device`` with AO and AI on the physics of a simulated rig profile."""

    def __init__(self, sim_profile: dict, *, device: str = "Dev1", faults=(), realtime: bool = False,
                 noise_seed: int | None = None):
        self.chain = Chain.from_profile(sim_profile)
        self.fs = float(sim_profile["fs_hz"])
        self.device = device
        self.faults = list(faults)
        self.realtime = realtime
        self.noise_seed = noise_seed
        self.tasks = {}
        self.trials = 0            # trials started (AI starts)
        self.ao_value = None       # the value on the AO pin, None before the first write
        self.ao_history = []       # every on-demand value written (the safe outputs)
        self._count = 0
        self._sp = None            # single-point state

    # -- helpers --------------------------------------------------------------------------------
    def _fault(self, kind):
        for f in self.faults:
            if f["kind"] == kind and f.get("trial", 0) == self.trials - 1:
                return f
        return None

    def _noise(self, n):
        if self.noise_seed is None or not self.chain.noise_rms:
            return np.zeros(n)
        return self.chain.noise_rms * np.random.default_rng(self.noise_seed).standard_normal(n)

    def _check_channel(self, phys):
        dev = phys.strip("/").split("/")[0]
        if dev != self.device or any(f["kind"] == "missing" and self.trials >= f.get("trial", 0)
                                     for f in self.faults):
            raise DaqError(f"Device identifier is invalid.\n\nDevice Specified: {dev}", -200220)

    # -- system ------------------------------------------------------------------------------------
    product_type = "PCI-6289"
    serial = 0x1A2B3C4D

    def get_system_info_attribute_string(self, attribute):
        if attribute == 0x193B:             # DAQmx_Sys_DevNames
            return "" if any(f["kind"] == "missing" for f in self.faults) else self.device
        raise NotModelled(f"system attribute {attribute:#x}")

    def get_device_attribute_string(self, device_name, attribute):
        if attribute == 0x631:              # DAQmx_Dev_ProductType
            return self.product_type
        raise NotModelled(f"device attribute {attribute:#x}")

    def get_device_attribute_uint32(self, device_name, attribute):
        if attribute == 0x632:              # DAQmx_Dev_SerialNum
            return self.serial
        raise NotModelled(f"device attribute {attribute:#x}")

    # -- task ----------------------------------------------------------------------------------
    def create_task(self, session_name):
        self._count += 1
        h = f"_task{self._count}"
        self.tasks[h] = _TaskState(session_name or h)
        return h, True

    def hash_task_handle(self, task_handle):
        return hash(task_handle)

    def get_task_attribute_string(self, task, attribute):
        if attribute == _NAME:
            return self.tasks[task].name
        raise NotModelled(f"task attribute {attribute:#x}")

    def get_task_attribute_uint32(self, task, attribute):
        if attribute == 0x2181:             # DAQmx_Task_NumChans
            t = self.tasks[task]
            return len(t.ai) + len(t.ao)
        raise NotModelled(f"task attribute {attribute:#x}")

    def get_write_attribute_uint32(self, task, attribute):
        if attribute == 0x217E:             # DAQmx_Write_NumChans
            return len(self.tasks[task].ao)
        raise NotModelled(f"write attribute {attribute:#x}")

    def get_read_attribute_uint32(self, task, attribute):
        if attribute == 0x217B:             # DAQmx_Read_NumChans
            return len(self.tasks[task].ai)
        raise NotModelled(f"read attribute {attribute:#x}")

    def clear_task(self, task):
        t = self.tasks.pop(task)
        if t.ai:
            self._sp = None

    def internal_get_last_created_chan(self):
        return self._last_chan

    def create_ai_voltage_chan(self, task, physical_channel, name_to_assign_to_channel, terminal_config,
                               min_val, max_val, units, custom_scale_name):
        self._check_channel(physical_channel)
        self.tasks[task].ai.append(physical_channel)
        self._last_chan = physical_channel

    def create_ao_voltage_chan(self, task, physical_channel, name_to_assign_to_channel, min_val, max_val,
                               units, custom_scale_name):
        self._check_channel(physical_channel)
        self.tasks[task].ao.append(physical_channel)
        self._last_chan = physical_channel

    def cfg_samp_clk_timing(self, task, rate, source, active_edge, sample_mode, samps_per_chan):
        t = self.tasks[task]
        if t.ao and source and source != f"/{self.device}/ai/SampleClock":
            raise DaqError(f"Source terminal to be routed could not be found on the device.\n\n"
                           f"Property: SampClk.Src\nSource Device: {self.device}\nSource Terminal: {source}",
                           -89120)
        t.rate, t.source, t.mode, t.n = float(rate), source, sample_mode, int(samps_per_chan)

    def _ao_task(self):
        return next((t for t in self.tasks.values() if t.ao and t.mode is not None), None)

    def start_task(self, task):
        t = self.tasks[task]
        t.running = True
        if not t.ai:
            return                                    # AO armed on the AI sample clock
        self.trials += 1
        ao = self._ao_task()
        if t.mode == AcquisitionType.HW_TIMED_SINGLE_POINT.value:
            if ao is None or not ao.running:
                raise NotModelled("single point without an AO task started on ai/SampleClock")
            nx = self.chain.b.size - 1
            self._sp = {"zi": np.zeros(max(nx, 1)), "k": 0, "t0": time.perf_counter(), "ai": t, "ao": ao,
                        "noise": self._noise(1 << 16)}
            if self.chain.hyst[0] != 0.0:
                raise NotModelled("single-point stepping of a hysteretic chain")
            return
        if ao is None or not ao.running or ao.data is None:
            u = np.full(t.n, self.ao_value or 0.0)
        else:
            if ao.n != t.n:
                raise NotModelled("AO and AI of different lengths")
            u = ao.data
            if self._fault("underflow"):
                raise DaqWriteError("Onboard device memory underflow. Because of system and/or bus-bandwidth "
                                    "limitations, the driver could not write data to the device fast enough "
                                    "to keep up with the device output rate.", -200621, 0)
        t.y, _, _, _ = open_loop(self.chain, u, self._noise(t.n))
        t.pos = 0
        if ao is not None and ao.data is not None:
            self.ao_value = float(u[-1])

    def stop_task(self, task):
        self.tasks[task].running = False

    def wait_until_task_done(self, task, time_to_wait):
        return None

    # -- analog output -------------------------------------------------------------------------
    def write_analog_f64(self, task, num_samps_per_chan, auto_start, timeout, data_layout, write_array):
        t = self.tasks[task]
        data = np.array(write_array, dtype=float).reshape(-1)
        if t.mode is None:                  # on demand
            self._on_demand(float(data[-1]))
            return int(num_samps_per_chan)
        t.data = data
        return int(num_samps_per_chan)

    def _on_demand(self, v):
        self.ao_value = v
        self.ao_history.append(v)

    def write_analog_scalar_f64(self, task, auto_start, timeout, value):
        t = self.tasks[task]
        sp = self._sp
        if t.mode is None:
            return self._on_demand(float(value))
        if sp is None:                      # before the start: the value held until the first tick
            self.ao_value = float(value)
            return None
        c = self.chain
        vd = float(quantize(value, c.dac_bits, c.dac_lo, c.dac_hi))
        va = min(max(c.amp_gain * vd, c.amp_lo), c.amp_hi)
        _, sp["zi"] = lfilter(c.b, c.a, [va], zi=sp["zi"])
        self.ao_value = vd
        sp["k"] += 1
        return None

    # -- analog input --------------------------------------------------------------------------
    def read_analog_f64(self, task, num_samps_per_chan, timeout, fill_mode, read_array):
        t = self.tasks[task]
        n = int(num_samps_per_chan)
        if self._fault("timeout"):
            raise DaqReadError("Some or all of the samples requested have not yet been acquired.", -200284, 0)
        f = self._fault("interrupt")
        if f:
            raise KeyboardInterrupt
        f = self._fault("short")
        got = min(n, t.n - t.pos) if not f else f.get("sample", n // 2)
        read_array[:got] = t.y[t.pos:t.pos + got]
        t.pos += got
        return read_array, got

    def read_analog_scalar_f64(self, task, timeout):
        sp = self._sp
        k = sp["k"]
        if self.realtime:
            due = sp["t0"] + k / self.fs
            now = time.perf_counter()
            if now > due + 1.0 / self.fs:
                warn = DaqWarning("Read not completed before the next sample clock.", 209800)
                warnings.warn(warn)
            while time.perf_counter() < due:
                pass
        for f in self.faults:
            if f.get("trial", 0) == self.trials - 1 and f.get("sample", 0) == k:
                if f["kind"] == "late":
                    warnings.warn(DaqWarning("DAQmx detected that the sample clock ticked more than once "
                                             "while waiting: samples were missed.", 209802))
                elif f["kind"] == "late_error":
                    raise DaqReadError("Read did not complete before the arrival of the next sample clock.",
                                       -209800, 0)
                elif f["kind"] == "interrupt":
                    raise KeyboardInterrupt
                elif f["kind"] == "sigint":         # a real Ctrl-C, delivered to this process
                    os.kill(os.getpid(), signal.SIGINT)
                elif f["kind"] == "timeout":
                    raise DaqReadError("Some or all of the samples requested have not yet been acquired.",
                                       -200284, 0)
        c = self.chain
        vs = c.sensor_offset + c.sensor_gain * sp["zi"][0] + sp["noise"][k % sp["noise"].size]
        return float(quantize(vs, c.adc_bits, c.adc_lo, c.adc_hi))


def _not_modelled(name):
    def method(self, *args, **kwargs):
        raise NotModelled(f"the DAQmx double does not model {name}()")
    method.__name__ = name
    return method


for _name in sorted(BaseInterpreter.__abstractmethods__):
    if _name not in CardDouble.__dict__:
        setattr(CardDouble, _name, _not_modelled(_name))
CardDouble.__abstractmethods__ = frozenset()
del _name


def modelled_methods() -> list:
    """The BaseInterpreter methods the double implements (each must be one nidaqmx declares)."""
    return [k for k, v in CardDouble.__dict__.items()
            if callable(v) and not k.startswith("_") and getattr(v, "__name__", "") == k
            and not getattr(v, "__qualname__", "").startswith("_not_modelled")]


@contextlib.contextmanager
def installed(card: CardDouble, monkeypatch=None):
    """nidaqmx talks to ``card`` instead of the NI-DAQmx library while the block runs."""
    original = nidaqmx.utils._select_interpreter

    def select(grpc_options=None, interpreter=None):
        return interpreter or card

    nidaqmx.utils._select_interpreter = select
    try:
        yield card
    finally:
        nidaqmx.utils._select_interpreter = original
