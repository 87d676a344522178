"""``mgs rig-emulator --from-bag BAG``: a recorded run published as a rig's drivers would.

No physics runs here: the data are those of the bag, loaded once, so the
emulator costs a few per cent of a core and the live twin has the machine to
itself (issue 18).  What is published, the topics and rates of
``ros2_ws/rigs/emulator.yaml`` (as :mod:`mgs_twin.rig.emulator`):

==================  =================================  =======================================
topic               type                               from the twin bag's
==================  =================================  =======================================
/rig/encoder        sensor_msgs/JointState             ``gearbox/state`` at 1 kHz (every 1 ms
                                                       stamp): pinion, gear angle [rad], speed
                                                       [rad/s]; a burst of 10 every 10 ms frame
/rig/brake          geometry_msgs/WrenchStamped        torque.z = the output coupling torque
                                                       (the torque flange) at the frame's end; 100 Hz
/rig/speed_ref      std_msgs/Float64                   the bag's scenario speed reference [rpm]; 10 Hz
/rig/accel          mgs_interfaces/VibrationFrame      ``gearbox/vibration``, the 8 bearing
                                                       accelerometers, frames of 10 ms (200 samples)
/rig/currents       mgs_interfaces/DriveFrame          ``motor/state`` phase currents and i_q,
                                                       frames of 10 ms (100 samples at 10 kHz)
==================  =================================  =======================================

A bag of ``mgs bag import`` (a real recording) is published as it is:
``/rig/vibration`` frames at their own DAQ frame size and ``/rig/load``
once a second.

Noise is in the data, never drawn while publishing: a twin bag holds the
models' noise-free outputs, so at load time the sensor noise of the physics
emulator is added once (0.02 m/s² rms on each accelerometer, 0.01 A on each
phase current and its q-axis part in i_q, 0.02 N·m on the torque flange; seeded by ``seed``; ``noise=False``
leaves the data as recorded); a loop repeats the same noise, as a recording
would.  An imported recording already has its sensors' noise and gets none.

Stamps are wall-clock time (``time.time_ns()`` when publishing starts, plus
``clock_offset_s``) plus the data's own time since the first published
frame, so sample times inside a frame stay those of the recording; frames
are published at their end, paced by ``rate`` (rate 2: twice as fast as
recorded, stamps still spaced as recorded, i.e. a rig clock running fast).

The end: the emulator **stops** after the bag's last frame (``loop=False``,
the default) or **loops** (``loop=True``, ``--loop``).  A loop cuts the
played part at a whole number of pinion revolutions (within the 10 ms
frame, the best cut of the last ~0.5 s), adds the angle advanced per loop
to the encoder's unwrapped angles and the played time to the stamps, so
angle and time go on without a jump; what remains at the seam is the phase
of the signals within one frame.

Drops (``drop_rate`` P, seeded): each 10 ms frame of each topic is lost with
probability P (encoder bursts, brake, accelerometer, currents).

Bad input is refused before anything is published, naming the bag: not a
bag, a live bag (``mgs live``: the rig's messages there are logged at receive
time beside the twin's; give the twin bag or the rig recording instead), a
bag without the topics needed (those present are listed), a bag too short
for one frame.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional

import numpy as np

from mgs_twin.rig.emulator import ACCEL_CHANNELS, CUR_NOISE, FRAME_NS, TORQUE_NOISE, VIB_NOISE

NS = 1_000_000_000
ENCODER_PERIOD_NS = 1_000_000            # 1 kHz encoder
#: the twin bag's topics needed (the namespace ``mgs``).
TWIN_TOPICS = {"drivetrain": "/mgs/gearbox/state", "vibration": "/mgs/gearbox/vibration",
               "drive": "/mgs/motor/state"}
RIG_TOPICS = {"encoder": "/rig/encoder", "brake": "/rig/brake", "speed_ref": "/rig/speed_ref",
              "accel": "/rig/accel", "currents": "/rig/currents"}


class FromBagError(ValueError):
    """A bag the from-bag emulator cannot publish (the message names the bag and why)."""


@dataclass(frozen=True)
class FromBagOptions:
    """Options of :func:`run_from_bag` (module docstring).

    rate : playback speed [1] (1: real time); loop : loop (else stop at the end);
    drop_rate : probability that a 10 ms frame of a topic is lost [1];
    noise : add the sensor noise to a twin bag's data at load time;
    start_s : skip the twin bag's first seconds (its start-up) [s];
    duration_s : stop after this many wall seconds (0: at the end, or never when looping);
    clock_offset_s : added to every stamp [s]; seed : drops and noise.
    """

    rate: float = 1.0
    loop: bool = False
    drop_rate: float = 0.0
    noise: bool = True
    start_s: float = 1.0
    duration_s: float = 0.0
    clock_offset_s: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        for name, lo, hi in (("rate", 0.01, 100.0), ("drop_rate", 0.0, 0.9), ("start_s", 0.0, 1e7),
                             ("duration_s", 0.0, 1e7)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"rig emulator --from-bag: {name} = {v!r} must be in [{lo:g}, {hi:g}]")
        if not math.isfinite(self.clock_offset_s) or abs(self.clock_offset_s) > 1e6:
            raise ValueError(f"rig emulator: clock offset {self.clock_offset_s!r} s must be finite, |x| <= 1e6")


@dataclass
class Recording:
    """A run cut into DAQ frames of ``FRAME_NS``, times relative to its first frame [ns].

    kind : "twin" or "imported".  Twin: ``enc_t`` (M,) stamps, ``enc_pos``, ``enc_vel`` (M, 2)
    pinion / gear [rad, rad/s], 10 per frame, plus one sample past the last frame (the loop's
    angle advance); ``brake`` (K,) [N*m]; ``speed_rpm`` (K,); ``vib`` (8, K*nv) [m/s²] at
    ``vib_rate`` [Hz]; ``cur`` (4, K*nc) i_a, i_b, i_c, i_q [A], ``cur_period_ns``; the first
    sample of frame k at k * frame_ns + ``vib_t0_ns`` (``cur_t0_ns``): one sample period, as
    the twin's frames hold the samples of (t_k, t_k+1].
    Imported: ``frames`` (the VibrationFrame values with t0 relative), ``load`` (or None).
    """

    bag: Path
    kind: str
    n_frames: int
    frame_ns: int = FRAME_NS
    enc_t: Optional[np.ndarray] = None
    enc_pos: Optional[np.ndarray] = None
    enc_vel: Optional[np.ndarray] = None
    brake: Optional[np.ndarray] = None
    speed_rpm: Optional[np.ndarray] = None
    vib: Optional[np.ndarray] = None
    vib_rate: float = 0.0
    cur: Optional[np.ndarray] = None
    cur_period_ns: int = 0
    vib_t0_ns: int = 0          # the first sample's time in a frame, after the frame's start [ns]
    cur_t0_ns: int = 0
    frames: Optional[list] = None
    load: Optional[float] = None
    topics: tuple = ()

    @property
    def duration_s(self) -> float:
        return self.n_frames * self.frame_ns * 1e-9


def _bag_info(bag: Path):
    from mgs_twin.bag import BagError, info
    bag = Path(bag)
    if not bag.exists():
        raise FromBagError(f"{bag}: no such bag folder")
    try:
        return info(bag)
    except BagError as exc:
        raise FromBagError(f"{bag}: not a bag the emulator can read: {exc}") from None


def load_recording(bag: Path, opts: FromBagOptions = FromBagOptions()) -> Recording:
    """Read ``bag`` (a twin bag or an ``mgs bag import`` bag) into DAQ frames; raises
    :class:`FromBagError` naming the bag and what is wrong (module docstring)."""
    from mgs_twin.rig.importer import LOAD_TOPIC, METADATA_NAME, VIBRATION_TOPIC
    bag = Path(bag)
    bi = _bag_info(bag)
    if "mgs_live" in bi.metadata:
        raise FromBagError(f"{bag}: a live bag (mgs live): its rig messages are logged at receive time beside "
                           f"the twin's; give the twin bag (mgs run) or the rig recording (mgs bag import)")
    have = sorted(bi.topics)
    if all(t in bi.topics for t in TWIN_TOPICS.values()):
        return _load_twin(bag, bi, opts)
    if VIBRATION_TOPIC in bi.topics and (METADATA_NAME in bi.metadata or not any(t.startswith("/mgs/") for t in have)):
        return _load_imported(bag, bi, VIBRATION_TOPIC, LOAD_TOPIC)
    missing = [t for t in TWIN_TOPICS.values() if t not in bi.topics]
    raise FromBagError(f"{bag}: not a recorded run the emulator can publish: a twin bag needs "
                       f"{', '.join(TWIN_TOPICS.values())} (missing: {', '.join(missing)}), a rig recording "
                       f"{VIBRATION_TOPIC}; the bag has: {', '.join(have) or 'no topics'}")


def _load_twin(bag: Path, bi, opts: FromBagOptions) -> Recording:
    from mgs_twin.bag import read_messages
    from mgs_twin.lockstep.schedule import OperatingSchedule
    from mgs_twin.scenario import ScenarioError, parse_scenario
    from mgs_twin.wire.conversions import PORTS

    start_ns = int(round(opts.start_s * NS))
    scen = None
    text = (bi.mgs_twin or {}).get("scenario")
    if text:
        try:
            scen = OperatingSchedule(parse_scenario(text, f"{bag.name} (stored scenario)"))
        except ScenarioError as exc:
            raise FromBagError(f"{bag}: its stored scenario cannot be read: {exc}") from None
    by_topic = {v: k for k, v in TWIN_TOPICS.items()}
    enc_t, enc_p, enc_v, out_t, out_tau = [], [], [], [], []
    vib_t0, vib_x, cur_t0, cur_x = [], [], [], []
    vib_rate, cur_period = None, None
    try:
        for m in read_messages(bag, topics=list(TWIN_TOPICS.values())):
            port = by_topic[m.topic]
            stamp, v = PORTS[port].decode(m.data)
            if port == "drivetrain":
                if stamp >= start_ns:
                    out_t.append(stamp)
                    out_tau.append(v.output_torque)
                    if stamp % ENCODER_PERIOD_NS == 0:
                        enc_t.append(stamp)
                        enc_p.append((v.pinion_angle, v.gear_angle))
                        enc_v.append((v.pinion_speed, v.gear_speed))
            elif port == "vibration":
                if v.t0_ns < start_ns:
                    continue
                if vib_rate is None:
                    vib_rate = float(v.sample_rate)
                    ch = list(v.channels)
                    missing = [c for c in ACCEL_CHANNELS if c not in ch]
                    if missing:
                        raise FromBagError(f"{bag}: {m.topic} has no channels {missing} (it has {ch})")
                    idx = [ch.index(c) for c in ACCEL_CHANNELS]
                vib_t0.append(int(v.t0_ns))
                vib_x.append(np.asarray(v.samples)[idx])
            else:
                if v.t0_ns < start_ns:
                    continue
                cur_period = int(v.sample_period_ns) if cur_period is None else cur_period
                cur_t0.append(int(v.t0_ns))
                cur_x.append(np.vstack([v.i_a, v.i_b, v.i_c, v.i_q, v.i_d]))
    except FromBagError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged bag: named, not a traceback
        raise FromBagError(f"{bag}: cannot read its messages: {type(exc).__name__}: {exc}") from None
    if not enc_t or not vib_x or not cur_x:
        raise FromBagError(f"{bag}: no data after --from {opts.start_s:g} s (the bag holds "
                           f"{bi.duration_ns * 1e-9:.3f} s)")
    t_a = enc_t[0]
    vib = np.concatenate(vib_x, axis=1)
    cur = np.concatenate(cur_x, axis=1)
    nv = int(round(vib_rate * FRAME_NS / NS))
    nc = int(round(FRAME_NS / cur_period))
    # the first vibration / current sample after t_a (a twin frame stamped t_k+1 holds the
    # samples of (t_k, t_k+1]: its t0 is t_k + one sample period)
    vib_off, cur_off = int(round(NS / vib_rate)), cur_period
    iv = int(round((t_a + vib_off - vib_t0[0]) * vib_rate / NS))
    ic = int(round((t_a + cur_off - cur_t0[0]) / cur_period))
    if iv < 0 or ic < 0:
        raise FromBagError(f"{bag}: its vibration or current frames start after its states (t0 "
                           f"{vib_t0[0]} / {cur_t0[0]} ns, first state {t_a} ns)")
    enc_t = np.asarray(enc_t, dtype=np.int64) - t_a
    per_frame = FRAME_NS // ENCODER_PERIOD_NS
    k_frames = min((len(enc_t) - 1) // per_frame, (vib.shape[1] - iv) // nv, (cur.shape[1] - ic) // nc)
    if k_frames < 1:
        raise FromBagError(f"{bag}: too short to publish one {FRAME_NS * 1e-6:g} ms frame after "
                           f"--from {opts.start_s:g} s")
    enc_p = np.asarray(enc_p)
    enc_v = np.asarray(enc_v)
    if opts.loop:                # cut at a whole number of pinion revolutions (module docstring)
        best, best_err = k_frames, math.inf
        for k in range(k_frames, max(0, k_frames - 50), -1):
            adv = enc_p[k * per_frame, 0] - enc_p[0, 0]
            err = abs(adv / (2 * math.pi) - round(adv / (2 * math.pi)))
            if err < best_err - 1e-9:
                best, best_err = k, err
        k_frames = best
    n_enc = k_frames * per_frame + 1
    out_t = np.asarray(out_t, dtype=np.int64) - t_a
    out_tau = np.asarray(out_tau, dtype=float)
    frame_end = (np.arange(k_frames) + 1) * FRAME_NS - (out_t[1] - out_t[0] if len(out_t) > 1 else 0)
    brake = out_tau[np.clip(np.searchsorted(out_t, frame_end), 0, len(out_tau) - 1)]
    vib = np.array(vib[:, iv:iv + k_frames * nv])
    cur, i_d = np.array(cur[:4, ic:ic + k_frames * nc]), cur[4, ic:ic + k_frames * nc]
    if opts.noise:               # the sensors' noise, once, into the data (module docstring)
        from mgs_twin.diagnosis.monitoring import q_axis_noise
        rng = np.random.default_rng(opts.seed + 2000)
        vib += VIB_NOISE * rng.standard_normal(vib.shape)
        n = CUR_NOISE * rng.standard_normal(cur[:3].shape)
        cur[3] += q_axis_noise(cur[0], cur[1], cur[2], i_d, cur[3], n)     # the drive's i_q: from the noisy phases
        cur[:3] += n
        brake = brake + TORQUE_NOISE * rng.standard_normal(brake.shape)
    if scen is not None:
        speed = np.array([scen.value("speed_ref", t_a + (k + 1) * FRAME_NS) * 60 / (2 * math.pi)
                          for k in range(k_frames)])
    else:                        # no scenario stored: the measured mean speed of each frame
        speed = enc_v[:k_frames * per_frame, 0].reshape(k_frames, per_frame).mean(axis=1) * 60 / (2 * math.pi)
    return Recording(bag=bag, kind="twin", n_frames=k_frames, enc_t=enc_t[:n_enc], enc_pos=enc_p[:n_enc],
                     enc_vel=enc_v[:n_enc], brake=brake, speed_rpm=speed, vib=vib, vib_rate=vib_rate,
                     cur=cur, cur_period_ns=cur_period, vib_t0_ns=vib_off, cur_t0_ns=cur_off,
                     topics=tuple(RIG_TOPICS.values()))


def _load_imported(bag: Path, bi, topic: str, load_topic: str) -> Recording:
    from mgs_twin.bag import read_messages
    from mgs_twin.wire.conversions import PORTS
    frames, load = [], None
    try:
        for m in read_messages(bag, topics=[topic, load_topic]):
            if m.topic == load_topic:
                import struct
                load = struct.unpack_from("<d", m.data, 4)[0]
                continue
            _, v = PORTS["vibration"].decode(m.data)
            frames.append(v)
    except Exception as exc:  # noqa: BLE001 - a damaged bag: named
        raise FromBagError(f"{bag}: cannot read its messages: {type(exc).__name__}: {exc}") from None
    if not frames:
        raise FromBagError(f"{bag}: {topic} has no frames")
    n = frames[0].samples.shape[1]
    fs = frames[0].sample_rate
    frame_ns = int(round(n * NS / fs))
    t0 = frames[0].t0_ns
    return Recording(bag=bag, kind="imported", n_frames=len(frames), frame_ns=frame_ns, frames=frames,
                     load=load, vib_rate=fs, topics=(topic,) + ((load_topic,) if load is not None else ()),
                     enc_t=np.asarray([f.t0_ns - t0 for f in frames], dtype=np.int64))


# ------------------------------------------------------------------ publishing
class _Publisher:
    """Encodes and publishes frame ``k`` of loop ``loop`` of a :class:`Recording`."""

    def __init__(self, node, rec: Recording, epoch_ns: int, rng, drop_rate: float):
        from geometry_msgs.msg import WrenchStamped
        from mgs_interfaces.msg import DriveFrame as DriveMsg, VibrationFrame as VibMsg
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from mgs_twin.live.bridge import _FAST
        from mgs_twin.wire.conversions import PORTS
        self.rec, self.epoch_ns, self.rng, self.drop_rate = rec, epoch_ns, rng, drop_rate
        self.joints, self.wrench, self.float64 = (_FAST[t] for t in (
            "sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped", "std_msgs/msg/Float64"))
        self.enc_vib, self.enc_drive = PORTS["vibration"].encode, PORTS["drive"].encode
        # 2 s of the 1 kHz encoder: a subscriber's busy moment loses nothing (as the bridge's RIG_QOS)
        qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        if rec.kind == "twin":
            self.pub = {"encoder": node.create_publisher(JointState, RIG_TOPICS["encoder"], qos),
                        "brake": node.create_publisher(WrenchStamped, RIG_TOPICS["brake"], qos),
                        "speed_ref": node.create_publisher(Float64, RIG_TOPICS["speed_ref"], qos),
                        "accel": node.create_publisher(VibMsg, RIG_TOPICS["accel"], qos),
                        "currents": node.create_publisher(DriveMsg, RIG_TOPICS["currents"], qos)}
            self.advance = rec.enc_pos[-1] - rec.enc_pos[0]       # angles advanced per loop [rad]
            self._empty = np.empty(0)
            self._wrench = {f"{k}_{a}": 0.0 for k in ("force", "torque") for a in "xyz"}
        else:
            self.pub = {"vibration": node.create_publisher(VibMsg, rec.topics[0], qos)}
            if rec.load is not None:
                self.pub["load"] = node.create_publisher(Float64, rec.topics[1], qos)
        self.dropped = 0
        self.published = 0

    def _lost(self) -> bool:
        if self.drop_rate > 0 and self.rng.random() < self.drop_rate:
            self.dropped += 1
            return True
        return False

    def frame(self, k: int, loop: int) -> None:
        rec = self.rec
        base = self.epoch_ns + loop * rec.n_frames * rec.frame_ns      # stamp of the loop's t = 0
        if rec.kind != "twin":
            f = rec.frames[k]
            if not self._lost():
                from mgs_gearbox.ports import VibrationFrame
                t0 = base + int(rec.enc_t[k])
                v = VibrationFrame(t0_ns=t0, sample_rate=f.sample_rate, channels=f.channels, units=f.units,
                                   samples=f.samples)
                self.pub["vibration"].publish(self.enc_vib(v, t0 + rec.frame_ns))
                self.published += 1
            if "load" in self.pub and k % max(1, int(round(NS / rec.frame_ns))) == 0:
                self.pub["load"].publish(self.float64.encode({"data": float(rec.load)}))
            return
        per = FRAME_NS // ENCODER_PERIOD_NS
        adv = self.advance * loop
        if not self._lost():                                   # encoder, 1 kHz, a burst of 10
            enc, pub = self.joints.encode, self.pub["encoder"].publish
            for j in range(k * per, (k + 1) * per):
                pub(enc({"stamp": base + int(rec.enc_t[j]), "frame_id": "encoder", "name": ["pinion", "gear"],
                         "position": rec.enc_pos[j] + adv, "velocity": rec.enc_vel[j], "effort": self._empty}))
            self.published += per
        t_end = base + (k + 1) * FRAME_NS
        if not self._lost():                                   # torque flange, 100 Hz
            w = self._wrench
            w.update(stamp=t_end, frame_id="brake", torque_z=float(rec.brake[k]))
            self.pub["brake"].publish(self.wrench.encode(w))
            self.published += 1
        if k % 10 == 0:                                        # speed reference, 10 Hz
            self.pub["speed_ref"].publish(self.float64.encode({"data": float(rec.speed_rpm[k])}))
            self.published += 1
        from mgs_gearbox.ports import VibrationFrame
        from mgs_motor.ports import DriveFrame
        nv = rec.vib.shape[1] // rec.n_frames
        if not self._lost():                                   # accelerometers
            v = VibrationFrame(t0_ns=base + k * FRAME_NS + rec.vib_t0_ns, sample_rate=rec.vib_rate, channels=ACCEL_CHANNELS,
                               units=("m/s^2",) * len(ACCEL_CHANNELS), samples=rec.vib[:, k * nv:(k + 1) * nv])
            self.pub["accel"].publish(self.enc_vib(v, t_end))
            self.published += 1
        nc = rec.cur.shape[1] // rec.n_frames
        if not self._lost():                                   # phase currents
            c = rec.cur[:, k * nc:(k + 1) * nc]
            e = self._empty
            f = DriveFrame(t0_ns=base + k * FRAME_NS + rec.cur_t0_ns, sample_period_ns=rec.cur_period_ns, i_a=c[0], i_b=c[1],
                           i_c=c[2], i_q=c[3], i_d=e, u_d=e, u_q=e, torque=e, omega_e=e, ump_x=0.0, ump_y=0.0)
            self.pub["currents"].publish(self.enc_drive(f, t_end))
            self.published += 1


@dataclass
class FromBagReport:
    frames: int                 # DAQ frames published (per topic, before drops)
    loops: int                  # complete passes through the bag
    messages: int               # messages published
    dropped: int                # frames dropped (all topics)
    wall_s: float
    cpu_s: float                # this process's CPU time while publishing [s]
    behind_max_s: float         # the most a frame was published after it was due [s]

    @property
    def cpu_share(self) -> float:
        """CPU time / wall time while publishing [fraction of one core]."""
        return self.cpu_s / self.wall_s if self.wall_s > 0 else math.nan


def run_from_bag(bag: Path, opts: FromBagOptions = FromBagOptions(), *, domain_id: Optional[int] = None,
                 log: Optional[Callable[[str], None]] = None,
                 should_stop: Callable[[], bool] = lambda: False) -> FromBagReport:
    """Publish the run recorded in ``bag`` (module docstring) until its end (or forever with
    ``opts.loop``), ``opts.duration_s`` of wall time, Ctrl-C or ``should_stop()``."""
    import rclpy
    from mgs_twin.guard.shm import ros_context
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    rec = load_recording(bag, opts)
    log(f"rig emulator: {rec.bag.name} ({'twin bag' if rec.kind == 'twin' else 'rig recording'}): "
        f"{rec.n_frames} frames of {rec.frame_ns * 1e-6:g} ms = {rec.duration_s:.2f} s, "
        f"{'looping' if opts.loop else 'stopping at the end'}, rate {opts.rate:g}"
        + (f", drop rate {opts.drop_rate:g}" if opts.drop_rate else ""))
    ctx = ros_context(domain_id=domain_id)
    node = rclpy.create_node("rig_emulator", context=ctx)
    rng = np.random.default_rng(opts.seed + 1000)
    pub = _Publisher(node, rec, 0, rng, opts.drop_rate)
    log("rig emulator: publishing")
    # the rig's clock: stamp = the wall clock when the data's time comes (+ the offset)
    mono0, cpu0 = time.monotonic(), time.process_time()
    pub.epoch_ns = time.time_ns() + int(round(opts.clock_offset_s * NS))
    n = 0
    behind = behind_said = 0.0
    try:
        while True:
            k, loop = n % rec.n_frames, n // rec.n_frames
            if loop > 0 and not opts.loop:
                break
            due = (n + 1) * rec.frame_ns * 1e-9 / opts.rate
            wall = time.monotonic() - mono0
            if opts.duration_s and max(wall, due) > opts.duration_s:
                break
            if should_stop():
                break
            if due > wall:
                time.sleep(due - wall)
            else:
                behind = max(behind, wall - due)
                if wall - due > 0.2 and wall - behind_said > 2.0:
                    behind_said = wall
                    log(f"rig emulator: BEHIND the wall clock by {wall - due:.2f} s (CPU?): data arrives late")
            pub.frame(k, loop)
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        wall = time.monotonic() - mono0
        rep = FromBagReport(frames=n, loops=n // rec.n_frames, messages=pub.published, dropped=pub.dropped,
                            wall_s=wall, cpu_s=time.process_time() - cpu0, behind_max_s=behind)
        log(f"rig emulator: {n} frames ({n * rec.frame_ns * 1e-9:.2f} s of data, {rep.loops} complete "
            f"pass(es)) in {wall:.2f} s wall; {rep.messages} messages, {rep.dropped} frames dropped; "
            f"CPU {rep.cpu_s:.2f} s = {100 * rep.cpu_share:.1f} % of a core; at most "
            f"{rep.behind_max_s * 1e3:.0f} ms behind")
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return rep


class EmulatorProcess:
    """``mgs rig-emulator --from-bag BAG ARGS...`` in a process of its own (tests, bench/live.py),
    returned once it publishes (a rig that is already running when ``mgs live`` starts).

    :meth:`stop` ends it with SIGINT (its node shuts down cleanly) and returns its stderr
    (the emulator's report: frames, drops, CPU).
    """

    def __init__(self, bag: Path, domain_id: int, *args, wait_s: float = 120.0):
        import subprocess
        import threading
        self.lines: List[str] = []
        self.proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "rig-emulator", "--domain",
                                      str(domain_id), "--from-bag", str(bag), *map(str, args)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self._publishing = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        t_end = time.monotonic() + wait_s
        while not self._publishing.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > t_end:
                self._reader.join(timeout=5)
                why = "exited" if self.proc.poll() is not None else f"did not publish within {wait_s:g} s"
                err = self.stop()
                raise RuntimeError(f"the from-bag emulator {why}: {err.strip()[-500:]}")

    def cpu_s(self) -> float:
        """The emulator process's CPU time so far (user + system, /proc) [s]; NaN once it is gone."""
        import os
        try:
            with open(f"/proc/{self.proc.pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return math.nan

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            if "rig emulator: publishing" in line:
                self._publishing.set()

    def stop(self, timeout_s: float = 20.0) -> str:
        import signal
        import subprocess
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=5)
        self.proc.stderr.close()
        return "".join(self.lines)

    def __enter__(self) -> "EmulatorProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
