"""The NI-DAQmx driver: one analog output (the amplifier's input), one analog input (the sensor).

Installed with ``pip install "ilcrun[nidaqmx]"`` (NI's ``nidaqmx`` package; the NI-DAQmx
runtime itself comes from NI). This module imports ``nidaqmx`` only when a driver is
opened or the machine is probed, so ilcrun works, and profiles validate, without it.

Two modes, chosen by the profile's ``mode``:

* ``buffered`` - one finite, hardware-timed trial: the AO task is clocked by the AI
  task's sample clock (``/Dev/ai/SampleClock``), so both start together and run on
  one clock for N samples; the command is written before the start, the measurement
  read into a preallocated array, with a timeout of the trial length plus
  ``timeout_margin_s``. It cannot close a feedback law inside the trial
  (``DriverInfo.can_feedback`` False).
* ``single_point`` - hardware-timed single-point: on every tick of the card's clock
  read one sample, compute ``u(n) = u_ff(n) + C(z)[r(n) - y(n)]`` and write one
  sample (Lee et al. 2008 eq. 4's in-trial feedback K). Usable only at rates the host
  keeps up with: every late sample (DAQmx -209800 / -209801 / -209802, as error or
  warning) fails the trial.

Whatever happens - end of a trial, an error, Ctrl-C, closing - the output is set to
``safe_output_v`` (default 0 V). A DAQmx error stops the trial as a
:class:`~ilcrun.errors.DriverFault` of one line with the DAQmx status code: the run
is recorded as failed and ``--resume`` repeats the iteration.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace

import numpy as np

from ilcrun.config.names import Name
from ilcrun.config.schema import Field, Optional, Section
from ilcrun.drivers.base import Driver, DriverInfo, FeedbackLaw, Task, Trial
from ilcrun.drivers.limits import limit_sample
from ilcrun.drivers.profile import MAX_FS_HZ, MAX_UM, MAX_VOLTS, TF_SCHEMA, _check_closed_loop, _check_tf
from ilcrun.errors import DriverFault, IlcrunError

_V = dict(min=-MAX_VOLTS, max=MAX_VOLTS)
_UM = dict(min=-MAX_UM, max=MAX_UM)
#: TerminalConfiguration members by profile name
TERMINALS = {"default": "DEFAULT", "rse": "RSE", "nrse": "NRSE", "diff": "DIFF", "pseudo_diff": "PSEUDO_DIFF"}
#: DAQmx status codes of a single-point loop that fell behind the sample clock
LATE_CODES = (-209800, -209801, -209802, 209800, 209801, 209802)

PROFILE_SCHEMA = Section({
    "name": Name(doc="profile name"),
    "description": Field("str", "", "what real setup this is"),
    "driver": Field("str", "nidaqmx", "driver that runs this profile"),
    "device": Field("str", doc="the DAQmx device name (NI MAX), e.g. Dev1"),
    "mode": Field("str", "buffered", "buffered (one finite trial, open loop) or single_point (hardware-timed "
                  "single-point: feedback closed sample by sample)", choices=("buffered", "single_point")),
    "fs_hz": Field("float", doc="sample clock in Hz", min=0, exclusive_min=True, max=MAX_FS_HZ),
    "ao": Section({
        "channel": Field("str", "ao0", "analog output channel (to the amplifier input)"),
        "range_v": Field("floats", doc="output range [low, high] in V", length=2, **_V),
        "bits": Field("int", 16, "D/A resolution in bits (the command quantum)", min=4, max=32),
    }),
    "ai": Section({
        "channel": Field("str", "ai0", "analog input channel (from the sensor monitor)"),
        "range_v": Field("floats", doc="input range [low, high] in V", length=2, **_V),
        "bits": Field("int", 16, "A/D resolution in bits", min=4, max=32),
        "terminal": Field("str", "default", "terminal configuration", choices=tuple(TERMINALS)),
    }),
    "amplifier": Section({
        "gain": Field("float", doc="amplifier volts per AO volt, nonzero", min=-1e4, max=1e4),
    }),
    "sensor": Section({
        "gain_v_per_um": Field("float", doc="sensor gain in V per um at the AI, nonzero", min=-1e6, max=1e6),
        "offset_v": Field("float", 0.0, "sensor output at 0 um in V", **_V),
        "noise_v_rms": Field("float", None, "measured RMS noise at the AI in V (null: unknown)", nullable=True,
                             min=0, max=MAX_VOLTS),
    }),
    "stroke_um": Field("floats", doc="actuator travel [low, high] in um", length=2, **_UM),
    "limits": Section({
        "command_v": Field("floats", None, "allowed command range [low, high] in AO volts (default: the AO "
                           "range)", nullable=True, length=2, **_V),
        "slew_v_per_s": Field("float", None, "largest allowed command rate in AO volts per second",
                              nullable=True, min=0, exclusive_min=True, max=1e12),
    }),
    "safe_output_v": Field("float", 0.0, "AO value after every trial, on errors, Ctrl-C and close", **_V),
    "timeout_margin_s": Field("float", 2.0, "a trial's timeout beyond its length, in s", min=0, max=3600),
    "feedback": Optional(TF_SCHEMA, doc="a fixed real-time controller {b, a} in z^-1 on e = r - y (AO V per "
                         "AI V), closed in single_point mode"),
    "model": Optional(Section({
        "description": Field("str", "", "how it was identified"),
        "plant": TF_SCHEMA,
        "feedback": Optional(TF_SCHEMA, doc="the fixed controller the model-based laws assume, or null"),
    }), doc="what was identified (ilcrun identify), AO V -> AI V, in z^-1"),
}, doc="an NI-DAQmx rig profile")


def _daqmx():
    """The nidaqmx package, or a one-line EnvironmentProblem when it is not installed."""
    try:
        import nidaqmx
        import nidaqmx.constants  # noqa: F401
        import nidaqmx.error_codes  # noqa: F401
        import nidaqmx.errors  # noqa: F401
        import nidaqmx.stream_readers  # noqa: F401
        import nidaqmx.stream_writers  # noqa: F401
        import nidaqmx.system  # noqa: F401
    except ImportError:
        from ilcrun.errors import EnvironmentProblem

        raise EnvironmentProblem('the nidaqmx package is not installed (pip install "ilcrun[nidaqmx]")') from None
    return nidaqmx


def daq_message(exc) -> str:
    """One line for a DAQmx error or warning: its first line of text and its status code."""
    text = " ".join(str(exc).split("\n\n")[0].split()) if str(exc).strip() else type(exc).__name__
    if text.startswith("Warning"):   # DaqWarning: "\nWarning N occurred.\n\n<message>"
        parts = [p for p in str(exc).split("\n\n") if p.strip()]
        text = " ".join(parts[1].split()) if len(parts) > 1 else text
    code = getattr(exc, "error_code", None)
    return f"DAQmx error {code}: {text}" if code is not None else f"DAQmx: {text}"


class NiDaqmx(Driver):
    """An NI multifunction card (AO to the amplifier, AI from the sensor) through NI-DAQmx."""

    name = "nidaqmx"
    PROFILE_SCHEMA = PROFILE_SCHEMA
    simulated = False
    can_feedback = False      # per profile: describe() declares it True in single_point mode
    _nidaqmx = None           # the nidaqmx package while the driver is open
    _last_v = None

    @classmethod
    def describe(cls, profile: dict) -> DriverInfo:
        """From the profile alone: the command quantum is one AO LSB, the noise floor the measured
        noise with the AI quantization noise, positions the stroke within what the AI reads;
        ``can_feedback`` only in single-point mode."""
        info = super().describe(profile)
        ao, ai, s = profile["ao"], profile["ai"], profile["sensor"]
        ao_lsb = (ao["range_v"][1] - ao["range_v"][0]) / (2 ** ao["bits"] - 1)
        ai_lsb = (ai["range_v"][1] - ai["range_v"][0]) / (2 ** ai["bits"] - 1)
        read = sorted((v - s["offset_v"]) / s["gain_v_per_um"] for v in ai["range_v"])
        lo, hi = profile["stroke_um"]
        noise = s.get("noise_v_rms")
        return replace(info, command_quantum_v=ao_lsb, can_feedback=profile["mode"] == "single_point",
                       position_range_um=(max(float(lo), read[0]), min(float(hi), read[1])),
                       noise_floor=None if noise is None else float(np.hypot(noise, ai_lsb / np.sqrt(12.0))))

    @classmethod
    def check_profile(cls, prof: dict, ctx) -> dict:
        with ctx.collecting():
            for key in (("ao", "range_v"), ("ai", "range_v"), ("stroke_um",), ("limits", "command_v")):
                v = prof
                for k in key:
                    v = v[k]
                if v is not None and not v[1] > v[0]:
                    ctx.report(ctx.error(key, f"high must exceed low, got [{v[0]:g}, {v[1]:g}]"))
            for key in (("amplifier", "gain"), ("sensor", "gain_v_per_um")):
                if prof[key[0]][key[1]] == 0:
                    ctx.report(ctx.error(key, "must be non-zero"))
            lo, hi = prof["ao"]["range_v"]
            if not lo <= prof["safe_output_v"] <= hi:
                ctx.report(ctx.error(("safe_output_v",), f"must lie within ao.range_v [{lo:g}, {hi:g}]"))
            if prof["limits"]["slew_v_per_s"] is not None and prof["safe_output_v"] != 0:
                ctx.report(ctx.error(("safe_output_v",), "must be 0 V with a slew limit: the runner's slew "
                                                         "limit starts every trial from 0 V"))
            cmd = prof["limits"]["command_v"]
            if cmd is not None and (cmd[0] < lo or cmd[1] > hi):
                ctx.report(ctx.error(("limits", "command_v"), f"must lie within ao.range_v [{lo:g}, {hi:g}]"))
            if prof["feedback"] is not None:
                with ctx.attempt():
                    _check_tf(prof["feedback"], ("feedback",), ctx, "feedback")
            model = prof["model"]
            if model is not None:
                with ctx.attempt():
                    _check_tf(model["plant"], ("model", "plant"), ctx, "model.plant")
                if model["feedback"] is not None:
                    with ctx.attempt():
                        _check_tf(model["feedback"], ("model", "feedback"), ctx, "model.feedback")
                        _check_closed_loop(model["plant"], model["feedback"], ("model", "feedback"), ctx)
        if prof["limits"]["command_v"] is None:
            prof["limits"]["command_v"] = list(prof["ao"]["range_v"])
        return prof

    @classmethod
    def feedback_hint(cls, profile: dict) -> str:
        """Why a feedback law is refused on this profile, and the two ways to have one."""
        return (f"rig '{profile['name']}' is in buffered mode; set mode: single_point to close it on the host "
                f"sample by sample, or close the feedback on the amplifier/controller and identify the closed axis")

    @classmethod
    def probe(cls) -> list:
        """Lines naming the DAQ devices of this machine; one line when the runtime is missing."""
        try:
            nidaqmx = _daqmx()
        except IlcrunError as exc:
            return [f"nidaqmx: {exc.message}"]
        try:
            devices = list(nidaqmx.system.System.local().devices)
        except nidaqmx.errors.DaqNotFoundError:
            return ["nidaqmx: the NI-DAQmx runtime is not installed on this machine (no DAQ devices)"]
        except (nidaqmx.errors.Error, OSError) as exc:
            return [f"nidaqmx: {daq_message(exc)}"]
        if not devices:
            return ["nidaqmx: NI-DAQmx runtime found, no DAQ devices"]
        lines = []
        for d in devices:
            try:
                lines.append(f"nidaqmx: {d.name} {d.product_type} (serial {d.serial_num:X})")
            except nidaqmx.errors.Error:
                lines.append(f"nidaqmx: {d.name}")
        return lines

    # -- the card ----------------------------------------------------------------------------------

    def _fault(self, exc) -> DriverFault:
        return DriverFault(f"device '{self.profile['device']}': {daq_message(exc)}")

    def open(self):
        """Check the device answers and set the output to the safe value."""
        self._nidaqmx = nidaqmx = _daqmx()
        try:
            self._safe()
        except nidaqmx.errors.DaqNotFoundError:
            self._nidaqmx = None
            raise DriverFault("the NI-DAQmx runtime is not installed on this machine") from None
        except nidaqmx.errors.Error as exc:
            self._nidaqmx = None
            raise self._fault(exc) from None

    def close(self):
        """Set the output to the safe value, whatever happened before."""
        nidaqmx = getattr(self, "_nidaqmx", None)
        if nidaqmx is None:
            return
        try:
            self._safe()
        except nidaqmx.errors.Error as exc:
            raise self._fault(exc) from None
        finally:
            self._nidaqmx = None

    def __exit__(self, *exc):
        """Close; a failing close never hides the error that ended the ``with`` block."""
        try:
            self.close()
        except DriverFault:
            if exc[0] is None:
                raise
        return False

    def _phys(self, section: str) -> str:
        return f"{self.profile['device']}/{self.profile[section]['channel']}"

    def _safe(self, start: float | None = None):
        """Write ``safe_output_v`` on demand (a task of its own: the trial's tasks are cleared first).

        From a known last output ``start`` and with a slew limit, the output ramps down at most
        one slew step per sample period (software-timed, so never faster); from an unknown one
        (a trial stopped part-way) it is set at once."""
        nidaqmx = self._nidaqmx
        lo, hi = self.profile["ao"]["range_v"]
        safe = float(self.profile["safe_output_v"])
        values = [safe]
        step, dt = self.info.slew_step_v, 1.0 / self.info.fs_hz
        if start is not None and math.isfinite(step) and abs(start - safe) > step:
            k = math.ceil(abs(start - safe) / step)
            values = list(start + (safe - start) * np.arange(1, k + 1) / k)
        with nidaqmx.Task() as t:
            t.ao_channels.add_ao_voltage_chan(self._phys("ao"), min_val=lo, max_val=hi)
            writer = nidaqmx.stream_writers.AnalogSingleChannelWriter(t.out_stream, auto_start=True)
            for i, v in enumerate(values):
                if i:
                    time.sleep(dt)
                writer.write_one_sample(float(v), timeout=float(self.profile["timeout_margin_s"]))
            t.stop()

    def _tasks(self, n: int, sample_mode):
        """The AI task (its sample clock the trial's clock) and the AO task clocked by it."""
        nidaqmx = self._nidaqmx
        c = nidaqmx.constants
        p = self.profile
        fs = float(p["fs_hz"])
        ai = nidaqmx.Task()
        try:
            ao = nidaqmx.Task()
        except BaseException:
            ai.close()
            raise
        try:
            ai.ai_channels.add_ai_voltage_chan(self._phys("ai"), terminal_config=c.TerminalConfiguration[
                TERMINALS[p["ai"]["terminal"]]], min_val=p["ai"]["range_v"][0], max_val=p["ai"]["range_v"][1])
            ao.ao_channels.add_ao_voltage_chan(self._phys("ao"), min_val=p["ao"]["range_v"][0],
                                               max_val=p["ao"]["range_v"][1])
            kw = {} if sample_mode is c.AcquisitionType.HW_TIMED_SINGLE_POINT else {"samps_per_chan": n}
            ai.timing.cfg_samp_clk_timing(fs, sample_mode=sample_mode, **kw)
            ao.timing.cfg_samp_clk_timing(fs, source=f"/{p['device']}/ai/SampleClock", sample_mode=sample_mode,
                                          **kw)
        except BaseException:
            ao.close()
            ai.close()
            raise
        return ai, ao

    def trial(self, command, task: Task, *, feedback: FeedbackLaw | None = None, channels=None) -> Trial:
        nidaqmx = self._nidaqmx
        if nidaqmx is None:
            raise DriverFault("the nidaqmx driver was not opened")
        u_ff = np.asarray(command, dtype=float)
        single = self.profile["mode"] == "single_point"
        if feedback is not None and not single:
            raise DriverFault("driver 'nidaqmx' in buffered mode cannot close a feedback law inside the trial")
        mode = nidaqmx.constants.AcquisitionType
        tasks = ()
        failed = True
        self._last_v = None       # the last output of a trial that ran to its end
        try:
            with warnings.catch_warnings():
                # a DAQmx warning (a late sample among them) is an error of the trial, never passed over
                warnings.simplefilter("error", nidaqmx.errors.DaqWarning)
                tasks = self._tasks(u_ff.size, mode.HW_TIMED_SINGLE_POINT if single else mode.FINITE)
                if single:
                    out = self._single_point(*tasks, u_ff, task, feedback)
                else:
                    out = self._buffered(*tasks, u_ff)
            failed = False
            return out
        except nidaqmx.errors.DaqNotFoundError:
            raise DriverFault("the NI-DAQmx runtime is not installed on this machine") from None
        except (nidaqmx.errors.Error, nidaqmx.errors.DaqWarning) as exc:
            raise self._fault(exc) from None
        finally:
            # the trial's tasks first (they hold the AO channel), then the safe output; on Ctrl-C too
            for t in tasks[::-1]:
                try:
                    t.close()
                except nidaqmx.errors.Error:
                    pass
            try:
                self._safe(None if failed else self._last_v)
            except nidaqmx.errors.Error as exc:
                if not failed:          # else the trial's own error is the one to report
                    raise self._fault(exc) from None

    def _timeout(self, n: int) -> float:
        return n / float(self.profile["fs_hz"]) + float(self.profile["timeout_margin_s"])

    def _buffered(self, ai, ao, u_ff) -> Trial:
        """One finite trial: AO written ahead and armed on AI's clock, both done after N samples."""
        nidaqmx = self._nidaqmx
        n = u_ff.size
        writer = nidaqmx.stream_writers.AnalogSingleChannelWriter(ao.out_stream, auto_start=False)
        reader = nidaqmx.stream_readers.AnalogSingleChannelReader(ai.in_stream)
        y = np.zeros(n)
        writer.write_many_sample(np.ascontiguousarray(u_ff), timeout=self._timeout(0))
        ao.start()                      # armed: it generates on AI's sample clock
        ai.start()                      # the clock starts: both run together
        got = reader.read_many_sample(y, number_of_samples_per_channel=n, timeout=self._timeout(n))
        if got != n:
            raise DriverFault(f"device '{self.profile['device']}': DAQmx error "
                              f"{nidaqmx.error_codes.DAQmxErrors.SAMPLES_NOT_YET_AVAILABLE.value}: "
                              f"the trial returned {got} of {n} samples")
        ao.wait_until_done(timeout=self._timeout(0))
        self._last_v = float(u_ff[-1]) if n else None
        return Trial(u=self._dac(u_ff), y=y)

    def _single_point(self, ai, ao, u_ff, task: Task, feedback: FeedbackLaw | None) -> Trial:
        """Hardware-timed single point: read y(n), u(n) = u_ff(n) + C(z)[r(n) - y(n)], write u(n)."""
        from scipy.signal import lfilter, lfiltic

        nidaqmx = self._nidaqmx
        n = u_ff.size
        writer = nidaqmx.stream_writers.AnalogSingleChannelWriter(ao.out_stream, auto_start=False)
        reader = nidaqmx.stream_readers.AnalogSingleChannelReader(ai.in_stream)
        y, u = np.zeros(n), np.zeros(n)
        r = np.asarray(task.r, dtype=float)
        b = np.asarray(feedback.b if feedback is not None else (0.0,), float)
        a = np.asarray(feedback.a if feedback is not None else (1.0,), float)
        zi = lfiltic(b, a, [])          # C(z)'s state (direct form II transposed), at rest
        e1 = np.zeros(1)
        timeout = 1.0 / float(self.profile["fs_hz"]) + float(self.profile["timeout_margin_s"])
        prev = float(self.profile["safe_output_v"])
        clipped = 0
        writer.write_one_sample(prev, timeout=timeout)     # the value held until the first tick
        ao.start()
        ai.start()
        for k in range(n):
            y[k] = reader.read_one_sample(timeout=timeout)
            e1[0] = r[k] - y[k]
            fb, zi = lfilter(b, a, e1, zi=zi)
            cmd = u_ff[k] + fb[0]
            v = limit_sample(cmd, prev, self.info)
            clipped += v != cmd
            writer.write_one_sample(v, timeout=timeout)
            u[k] = prev = v
        self._last_v = prev
        return Trial(u=self._dac(u), y=y, clipped=int(clipped))

    def _dac(self, u):
        """The command as the D/A converter puts it out (its nearest code), in AO volts."""
        from ilcrun.drivers.kernel import quantize

        ao = self.profile["ao"]
        return quantize(u, ao["bits"], *ao["range_v"])


__all__ = ["NiDaqmx", "PROFILE_SCHEMA", "daq_message"]
