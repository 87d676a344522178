"""``mgs rig-emulator``: a stand-in for the test rig, publishing as its drivers would.

It runs the twin's own physics (the batch models of
:func:`mgs_twin.lockstep.participants.build_models`: speed loop, drive, drivetrain,
paper Eqs. 2-25) in this process, stepped in real time, with a crack of
depth ``--crack`` that the live twin is not told about, and publishes what
a rig's drivers publish (topics of ``ros2_ws/rigs/emulator.yaml``), stamped
with the emulator's wall clock (``--clock-offset`` seconds added: a rig
whose clock is not synchronised with the twin's host):

==================  =================================  =======================================
topic               type                               content, rate
==================  =================================  =======================================
/rig/encoder        sensor_msgs/JointState             joints pinion, gear: unwrapped angle [rad],
                                                       speed [rad/s]; 1 kHz (burst of 10 / 10 ms)
/rig/brake          geometry_msgs/WrenchStamped        torque.z = the powder brake's torque (its reaction
                                                       torque cell) [N*m] + noise; 100 Hz
/rig/speed_ref      std_msgs/Float64                   speed reference [rpm]; 10 Hz
/rig/accel          mgs_interfaces/VibrationFrame      bearing-housing accelerations [m/s^2] + noise,
                                                       20 kHz in frames of 10 ms
/rig/currents       mgs_interfaces/DriveFrame          phase currents [A] + noise, i_q from the noisy
                                                       phases; 10 kHz in frames of 10 ms
==================  =================================  =======================================

Sensor noise (white Gaussian, the levels of :class:`mgs_twin.diagnosis.monitoring.SensorNoise`):
0.02 m/s^2 rms on each accelerometer channel, 0.01 A rms on each phase
current (and in i_q its q-axis part, monitoring.q_axis_noise, as a drive computes i_q
from the phases it measures), 0.02 N*m rms on the torque flange.  ``--drop P``: each 10 ms frame
of each topic is lost with probability P, and a vibration frame is
published late (after the next one) with probability P/2.  ``--pause-at S
--pause-for S``: the drivers stop publishing (the physics keeps running), a
rig whose DAQ hangs.  ``--speed-step AT:RPM`` / ``--load-step AT:NM``
(repeatable): the operator changes the speed reference / brake torque AT
wall seconds after the start.  ``--bad-values P``: an encoder message carries NaN or
1e6 rpm with probability P (garbage the twin must reject).

The physics is warmed up for ``--warmup`` simulated seconds before the
first message (as fast as it runs), so the rig is at its operating point
when the twin connects.  If the emulator falls behind the wall clock by
more than 0.2 s it says so on stderr (its stamps stay those of its
simulated time: the twin sees late data, never wrong stamps).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from mgs_twin.diagnosis.monitoring import q_axis_noise
from mgs_twin.lockstep.participants import build_models
from mgs_twin.scenario import load_scenario
from mgs_twin.lockstep.schedule import Event, OperatingSchedule, ParticipantCore, wire

FRAME_NS = 10_000_000            # DAQ frame [ns]
ACCEL_CHANNELS = tuple(f"bearing{i}_{ax}_acc" for i in (1, 2, 3, 4) for ax in ("x", "y"))
VIB_NOISE, CUR_NOISE, TORQUE_NOISE = 0.02, 0.01, 0.02   # [m/s^2], [A], [N*m] rms


@dataclass(frozen=True)
class EmulatorOptions:
    crack: float = 0.0            # pinion crack depth ratio [1] (hidden from the twin)
    speed_rpm: float = 1000.0     # motor speed reference [rpm]
    load_nm: float = 5.0          # brake torque [N*m]
    drop: float = 0.0             # frame loss probability [1]
    clock_offset_s: float = 0.0   # added to every stamp [s]
    duration_s: float = 0.0       # 0: until interrupted [s of wall time]
    warmup_s: float = 1.0         # simulated before publishing [s]
    pause_at_s: float = -1.0      # stop publishing at this wall time after the start [s] (< 0: never)
    pause_for_s: float = 0.0
    bad_values: float = 0.0       # probability of a garbage encoder message [1]
    seed: int = 1
    speed_steps: Tuple[Tuple[float, float], ...] = ()   # (wall s after the start, rpm)
    load_steps: Tuple[Tuple[float, float], ...] = ()    # (wall s after the start, N*m)

    def __post_init__(self) -> None:
        for name, lo, hi in (("crack", 0.0, 0.95), ("drop", 0.0, 0.9), ("bad_values", 0.0, 1.0),
                             ("speed_rpm", 50.0, 3000.0), ("load_nm", 0.0, 10.0),
                             ("duration_s", 0.0, 1e7), ("warmup_s", 0.0, 60.0), ("pause_for_s", 0.0, 1e7)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"rig emulator: {name} = {v!r} must be in [{lo:g}, {hi:g}]")
        for name, lo, hi in (("speed_steps", 50.0, 3000.0), ("load_steps", 0.0, 10.0)):
            for at, v in getattr(self, name):
                if not (math.isfinite(at) and at >= 0 and math.isfinite(v) and lo <= v <= hi):
                    raise ValueError(f"rig emulator: {name} entry {at:g}:{v:g} must be AT >= 0 s and a value "
                                     f"in [{lo:g}, {hi:g}]")
        if not math.isfinite(self.clock_offset_s) or abs(self.clock_offset_s) > 1e6:
            raise ValueError(f"rig emulator: clock offset {self.clock_offset_s!r} s must be finite, |x| <= 1e6")


class RigPhysics:
    """The twin's batch models stepped incrementally (the Jacobi schedule of
    :func:`mgs_twin.lockstep.schedule.run_batch`), one DAQ frame at a time."""

    def __init__(self, opts: EmulatorOptions, step_ns: int = 1_000_000):
        duration = max(opts.duration_s, 0.0) + opts.warmup_s + 10.0 if opts.duration_s else 86400.0 * 7
        duration = math.ceil(duration)
        self.scenario = load_scenario("default").with_overrides(
            speed_rpm=opts.speed_rpm, load_nm=opts.load_nm, crack=opts.crack, duration_s=float(duration),
            step_us=step_ns / 1000.0, seed=opts.seed)
        models = build_models(("controller", "motor", "gearbox"), self.scenario)
        wiring = wire(models)
        self.schedule = sched = OperatingSchedule(self.scenario)
        self.step_ns = self.scenario.step_ns
        self.cores = [ParticipantCore(m, wiring.message_inputs(m), sched, self.step_ns,
                                      self.scenario.duration_ns) for m in models]
        self._consumers = {p: [c for c in self.cores if p in c.message_inputs] for p in wiring.producers}
        for c in self.cores:
            c.horizon_ns = self.scenario.duration_ns
        self._out: Dict[str, List[Any]] = {}
        for c in self.cores:
            self._deliver(0, c.initial_outputs())
        self.t_ns = 0

    def _deliver(self, stamp: int, outputs) -> None:
        for port, value in outputs.items():
            self._out.setdefault(port, []).append((stamp, value))
            for c in self._consumers.get(port, ()):
                c.offer(port, stamp, value)

    def set(self, port: str, value: float) -> None:
        """A rig operator's change (``speed_ref`` [rad/s], ``load_torque`` [N*m]) from now on."""
        self.schedule.add(Event(self.t_ns, port, float(value)))

    def advance(self, n_steps: int) -> Dict[str, List[Any]]:
        """Step ``n_steps`` exchange steps; the outputs produced, by port: [(stamp, value)]."""
        self._out = {}
        for _ in range(n_steps):
            produced = [c.step() for c in self.cores]
            for stamp, outputs in produced:
                self._deliver(stamp, outputs)
        self.t_ns = self.cores[0].t_ns
        return self._out


def run_emulator(opts: EmulatorOptions, *, domain_id: Optional[int] = None, log=None) -> int:
    """Publish the emulated rig until ``duration_s`` of wall time (or Ctrl-C). Returns 0."""
    import rclpy
    from mgs_twin.guard.shm import ros_context
    from geometry_msgs.msg import WrenchStamped
    from mgs_interfaces.msg import DriveFrame as DriveMsg, VibrationFrame as VibMsg
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from mgs_gearbox.ports import VibrationFrame
    from mgs_motor.ports import DriveFrame

    from mgs_twin.wire.conversions import PORTS
    from mgs_twin.live.bridge import _FAST
    JOINTS, WRENCH, FLOAT64 = (_FAST[f"{t}"] for t in ("sensor_msgs/msg/JointState",
                                                       "geometry_msgs/msg/WrenchStamped", "std_msgs/msg/Float64"))

    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    phys = RigPhysics(opts)
    steps_per_frame = FRAME_NS // phys.step_ns
    warm = int(round(opts.warmup_s * 1e9 / FRAME_NS))
    t0 = time.monotonic()
    for _ in range(warm):
        phys.advance(steps_per_frame)
    log(f"rig emulator: warmed up {opts.warmup_s:g} s of physics in {time.monotonic() - t0:.1f} s "
        f"(crack {opts.crack:g}, {opts.speed_rpm:g} rpm, {opts.load_nm:g} N*m)")
    rng = np.random.default_rng(opts.seed + 1000)

    ctx = ros_context(domain_id=domain_id)
    node = rclpy.create_node("rig_emulator", context=ctx)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub_enc = node.create_publisher(JointState, "/rig/encoder", qos)
    pub_brk = node.create_publisher(WrenchStamped, "/rig/brake", qos)
    pub_ref = node.create_publisher(Float64, "/rig/speed_ref", qos)
    pub_vib = node.create_publisher(VibMsg, "/rig/accel", qos)
    pub_cur = node.create_publisher(DriveMsg, "/rig/currents", qos)
    # rig stamp of simulated time t: the wall clock at which t is (now) + the clock offset
    offset_ns = int(round(opts.clock_offset_s * 1e9))
    mono_start = time.monotonic()
    epoch_ns = time.time_ns() - phys.t_ns + offset_ns
    sim_start = phys.t_ns
    held: Optional[Any] = None
    speed_steps, load_steps = sorted(opts.speed_steps), sorted(opts.load_steps)
    speed_rpm = opts.speed_rpm
    k = 0
    behind_said = 0.0
    published = dropped = 0
    try:
        while True:
            wall = time.monotonic() - mono_start
            if opts.duration_s and wall >= opts.duration_s:
                break
            due = (k + 1) * FRAME_NS * 1e-9
            if due > wall:
                time.sleep(due - wall)
            elif wall - due > 0.2 and wall - behind_said > 2.0:
                behind_said = wall
                log(f"rig emulator: BEHIND the wall clock by {wall - due:.2f} s (CPU?): data arrives late")
            for port, steps, scale in (("speed_ref", speed_steps, 2 * math.pi / 60), ("load_torque", load_steps, 1.0)):
                while steps and steps[0][0] <= wall:
                    at, v = steps.pop(0)
                    phys.set(port, v * scale)
                    if port == "speed_ref":
                        speed_rpm = v
                    log(f"rig emulator: {port} -> {v:g} at {wall:.2f} s")
            out = phys.advance(steps_per_frame)
            k += 1
            paused = opts.pause_at_s >= 0 and opts.pause_at_s <= wall < opts.pause_at_s + opts.pause_for_s
            if paused:
                continue
            def lost() -> bool:
                return opts.drop > 0 and rng.random() < opts.drop

            # encoder, 1 kHz
            if not lost():
                for t, s in out["drivetrain"]:
                    v = float(s.pinion_speed)
                    if opts.bad_values and rng.random() < opts.bad_values:
                        v = math.nan if rng.random() < 0.5 else 1e6 * 2 * math.pi / 60
                    pub_enc.publish(JOINTS.encode({
                        "stamp": epoch_ns + t, "frame_id": "encoder", "name": ["pinion", "gear"],
                        "position": np.array([s.pinion_angle, s.gear_angle]),
                        "velocity": np.array([v, s.gear_speed]), "effort": np.empty(0)}))
            # torque flange, 100 Hz (the last state of the frame)
            t_last, s_last = out["drivetrain"][-1]
            if not lost():
                w = {f"{k}_{a}": 0.0 for k in ("force", "torque") for a in "xyz"}
                w.update(stamp=epoch_ns + t_last, frame_id="brake",
                         torque_z=phys.schedule.value("load_torque", t_last) + TORQUE_NOISE * rng.standard_normal())
                pub_brk.publish(WRENCH.encode(w))
            if k % 10 == 0:
                pub_ref.publish(FLOAT64.encode({"data": float(speed_rpm)}))
            # accelerometers, 20 kHz
            vf = out["vibration"]
            ch = list(vf[0][1].channels)
            idx = [ch.index(c) for c in ACCEL_CHANNELS]
            x = np.concatenate([v.samples[idx] for _, v in vf], axis=1)
            x = x + VIB_NOISE * rng.standard_normal(x.shape)
            frame = VibrationFrame(t0_ns=epoch_ns + vf[0][1].t0_ns, sample_rate=vf[0][1].sample_rate,
                                   channels=ACCEL_CHANNELS, units=("m/s^2",) * len(ACCEL_CHANNELS), samples=x)
            vm = PORTS["vibration"].encode(frame, epoch_ns + vf[-1][0])
            if lost():
                dropped += 1
            elif held is None and opts.drop > 0 and rng.random() < opts.drop / 2:
                held = vm
            else:
                pub_vib.publish(vm)
                if held is not None:
                    pub_vib.publish(held)
                    held = None
                published += 1
            # phase currents, 10 kHz, and the i_q the drive computes from them as measured
            df = out["drive"]
            cur = {name: np.concatenate([getattr(v, name) for _, v in df]) for name in ("i_a", "i_b", "i_c", "i_q")}
            i_d = np.concatenate([v.i_d for _, v in df])
            n = cur["i_a"].size
            noise = np.stack([CUR_NOISE * rng.standard_normal(n) for _ in range(3)])
            cur["i_q"] = cur["i_q"] + q_axis_noise(cur["i_a"], cur["i_b"], cur["i_c"], i_d, cur["i_q"], noise)
            for j, name in enumerate(("i_a", "i_b", "i_c")):
                cur[name] = cur[name] + noise[j]
            empty = np.empty(0)
            frame = DriveFrame(t0_ns=epoch_ns + df[0][1].t0_ns, sample_period_ns=df[0][1].sample_period_ns,
                               i_d=empty, u_d=empty, u_q=empty, torque=empty, omega_e=empty,
                               ump_x=0.0, ump_y=0.0, **cur)
            if not lost():
                pub_cur.publish(PORTS["drive"].encode(frame, epoch_ns + df[-1][0]))
    except KeyboardInterrupt:
        pass
    finally:
        sim = (phys.t_ns - sim_start) * 1e-9
        wall = time.monotonic() - mono_start
        log(f"rig emulator: {sim:.2f} s published in {wall:.2f} s wall; {dropped} vibration frames dropped")
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return 0
