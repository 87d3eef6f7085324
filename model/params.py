"""Lumped muscle parameters (§2.1.2, Table 1, Eq. 4) and the settings that make the model walk.

Joint torques are lumped into linear rotational springs, T = −k_ijp·(θ_ij − θ⁰_ijp), with k_ijp in
Nm/deg for side i, joint j, phase p (1 SS, 2 DS, 3 SW) and a rest angle θ⁰_ijp; the paper's linear
fits of Winter's torque–angle data imply such an intercept, which Table 1 does not print (Table 1's
values are `MuscleParams.paper()`, all rest angles 0). The trailing ankle's push-off during DS is a
constant plantar-flexing torque r_i32·M0 (Eq. 4). See docs/equations.md for every choice.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from .errors import ModelInputError

PHASES = {1: "single stance", 2: "double stance", 3: "swing"}
JOINTS = {1: "hip", 2: "knee", 3: "ankle"}


def _key(side: int, joint: int, phase: int) -> str:
    if side not in (1, 2) or joint not in JOINTS or phase not in PHASES:
        raise ModelInputError(f"k_{side}{joint}{phase}: expected side 1|2, joint 1|2|3, phase 1|2|3")
    return f"{side}{joint}{phase}"


def _symmetric(values: dict[tuple[int, int], float]) -> dict[str, float]:
    return {f"{i}{j}{p}": v for (j, p), v in values.items() for i in (1, 2)}


@dataclass(frozen=True)
class MuscleParams:
    """Lumped muscle parameters and joint-model settings (all public values in deg, Nm, kg, Hz).

    stiffness_nm_per_deg / rest_deg: keys "ijp" (side, joint, phase), e.g. "213" right hip in swing.
    assist_nm_per_deg: an assistive device's stiffness added to k_ijp (§3.3), same keys.
    damping_nms_per_deg: viscous joint damping per "ij" (§3.2); none in `paper()`.
    push_off_nm_per_kg: r_i32 per side "1"/"2" (Eq. 4), acting at the trailing ankle in DS.
    push_off_knee_fraction: share of the push-off torque that also flexes the trailing knee (the
        gastrocnemius crosses both joints); 0 is the paper's pure ankle torque.
    push_off_end_deg: trailing-ankle angle at which the plantar flexors' push-off is spent; the
        trailing leg then leaves the ground (toe-off). None: toe-off only when the toe unloads.
    swing_knee_stop: "lock" (paper, §2.4: locked straight once flexion reaches 0) or "one_sided"
        (a stop that only prevents hyper-extension).
    swing_ankle_hz / swing_ankle_damping / swing_ankle_target_deg: the swing ankle's return to
        its target angle (§2.4 gives no equation for it; dorsiflexion +, 0 = neutral in `paper()`)
        as a second-order motion of natural frequency f and damping ratio ζ, locked at the target
        once it gets there; the return starts once the toe has risen ``toe_clearance_m`` (until
        then the ankle keeps its toe-off angle: the foot has no rotational inertia, and turning it
        toe-down while the toe is on the ground would push the toe into the floor).
    heel_strike_contact_s: the heel strike's contact time τ (s) in the contact law of
        `model.transitions`: the trailing foot stays on the ground if the rigid impact's vertical
        impulse on it plus its pre-impact load × τ is ≥ 0. 0 is the rigid law (`paper()`).
    swing_ankle_early_return: a swing ankle that leaves the ground plantar-flexed of its target
        starts its return at toe-off (dorsiflexing lifts the toe); False (`paper()`): always held
        until the toe has cleared.
    heel_rocker_ratio: κ of the heel rocker (docs/equations.md §4): the landing foot strikes with its
        heel and rolls flat about it, its pitch changing at κ times the stance leg's rate (the
        pretibial muscles lowering the foot; κ = 1 is a locked ankle), until the toe lands (foot
        flat), after which the leg pivots about its ankle, L3 above the floor. 0 (`paper()`): the
        foot is set flat about its ankle at heel contact, as the paper's Eq. 13 (that ankle stays
        at its contact height, above L3, for the rest of the stance).
    heel_off_ankle_deg / heel_off_ratio / heel_off_ramp_deg: the forefoot rocker (heel-off,
        docs/equations.md §3): once the flat stance foot's ankle has dorsiflexed to
        ``heel_off_ankle_deg`` in single stance, the heel rises and the foot rotates about its toe tip,
        its pitch geared to the stance shank, ψ = −κ_f·g(s₀ − s) (g(u) = u²/2w up to u = w, then
        u − w/2; s the shank's inclination, w = ``heel_off_ramp_deg``, κ_f = ``heel_off_ratio``), so
        the ankle plantar-flexes through late stance and double stance. None: off (`paper()`).
    size_reference: (sex, stature_m, mass_kg) of the subject the lumped values are stated for (e.g.
        ``("male", 1.70, 88.0)``, the calibration's default cycle); for another subject every spring,
        damper, push-off, brake and the landing knee's impulse limit is scaled by dynamic similarity
        (moments ∝ body weight × leg length; `kernels.for_body`, docs/equations.md §7 "Size
        scaling"), so two subjects of one sex walk dynamically similar gaits. None (the default set and
        `paper()`): the values are absolute, the same Nm/deg for every subject, as Table 1.
    landing_knee_impulse_nms: the landing knee in the heel-strike impact (docs/equations.md §4, "The
        landing knee in the impact"), with the yielding stance knee only: None (`paper()` and the sets
        before session 7) rigid, locked where it landed during the impact and at rest after it; a
        number J ≥ 0 (N·m·s) the largest impulsive moment its muscles transmit (about the knee
        extensors' moment times the contact time; 0: a free hinge): where the rigid lock would need
        more, the knee leaves the impact moving, with exactly J across it.
    swing_knee_brake_deg / _nm_per_deg / _nms_per_deg: the terminal-swing knee brake (hamstrings):
        below this swing-knee flexion a one-sided flexing torque k_b·δ − d_b·(δ/θ_b)·θ̇_2 (δ the
        extension past θ_b; never pulling) slows the shank before heel strike. 0: off (`paper()`).
    """

    stiffness_nm_per_deg: dict = field(default_factory=dict)
    rest_deg: dict = field(default_factory=dict)
    assist_nm_per_deg: dict = field(default_factory=dict)
    damping_nms_per_deg: dict = field(default_factory=dict)
    push_off_nm_per_kg: dict = field(default_factory=lambda: {"1": 1.7381, "2": 1.7381})
    push_off_knee_fraction: float = 0.1745
    push_off_end_deg: float | None = -5.4721
    swing_knee_stop: str = "lock"
    swing_ankle_hz: float = 3.0
    swing_ankle_damping: float = 0.7
    swing_ankle_target_deg: float = 10.2739
    toe_clearance_m: float = 0.01
    heel_strike_contact_s: float = 0.01
    swing_ankle_early_return: bool = True
    heel_rocker_ratio: float = 7.4529
    swing_knee_brake_deg: float | None = None
    swing_knee_brake_nm_per_deg: float | None = None
    swing_knee_brake_nms_per_deg: float | None = None
    stance_knee_yield: bool = True
    stance_knee_stiffness_nm_per_deg: float = 14.527
    stance_knee_rest_deg: float = 7.1138
    stance_knee_damping_nms_per_deg: float = 0.0232
    heel_off_ankle_deg: float | None = None
    heel_off_ratio: float = 2.0
    heel_off_ramp_deg: float = 5.0
    landing_knee_impulse_nms: float | None = None
    size_reference: tuple | None = None

    def __post_init__(self) -> None:
        default_set = not self.stiffness_nm_per_deg
        for name, value in zip(("swing_knee_brake_deg", "swing_knee_brake_nm_per_deg", "swing_knee_brake_nms_per_deg"),
                               DEFAULT_KNEE_BRAKE):
            if getattr(self, name) is None:
                object.__setattr__(self, name, float(value) if default_set else 0.0)
        if not self.stiffness_nm_per_deg:
            object.__setattr__(self, "stiffness_nm_per_deg", DEFAULT_STIFFNESS.copy())
            if not self.rest_deg:
                object.__setattr__(self, "rest_deg", DEFAULT_REST.copy())
            if not self.damping_nms_per_deg:
                object.__setattr__(self, "damping_nms_per_deg", DEFAULT_DAMPING.copy())
        for name in ("stiffness_nm_per_deg", "rest_deg", "assist_nm_per_deg"):
            for key, value in getattr(self, name).items():
                if len(key) != 3:
                    raise ModelInputError(f"{name}[{key!r}]: expected a key 'ijp' (side, joint, phase)")
                _key(int(key[0]), int(key[1]), int(key[2]))
                if not math.isfinite(float(value)):
                    raise ModelInputError(f"{name}[{key!r}]={value!r}: expected a finite number")
        for key, value in self.push_off_nm_per_kg.items():
            if key not in ("1", "2") or not math.isfinite(float(value)):
                raise ModelInputError(f"push_off_nm_per_kg[{key!r}]={value!r}: expected sides '1'/'2' and finite Nm/kg")
        if self.swing_knee_stop not in ("lock", "one_sided"):
            raise ModelInputError(f"swing_knee_stop={self.swing_knee_stop!r}: expected 'lock' or 'one_sided'")
        if self.landing_knee_impulse_nms is not None and not (
                math.isfinite(self.landing_knee_impulse_nms) and 0.0 <= self.landing_knee_impulse_nms <= 100.0):
            raise ModelInputError(f"landing_knee_impulse_nms={self.landing_knee_impulse_nms}: expected None (rigid) "
                                  "or 0..100 N·m·s")
        if not 0.0 <= self.push_off_knee_fraction <= 1.0:
            raise ModelInputError(f"push_off_knee_fraction={self.push_off_knee_fraction}: expected 0..1")
        if self.swing_ankle_hz <= 0 or self.swing_ankle_damping <= 0:
            raise ModelInputError("swing_ankle_hz and swing_ankle_damping: expected positive numbers")
        if not (0.0 <= self.swing_knee_brake_deg <= 90.0 and self.swing_knee_brake_nm_per_deg >= 0.0
                and self.swing_knee_brake_nms_per_deg >= 0.0):
            raise ModelInputError("swing_knee_brake_deg (0..90), swing_knee_brake_nm_per_deg, swing_knee_brake_nms_per_deg: "
                                  "expected non-negative numbers")
        if not (math.isfinite(self.stance_knee_stiffness_nm_per_deg) and self.stance_knee_stiffness_nm_per_deg >= 0.0
                and math.isfinite(self.stance_knee_damping_nms_per_deg) and self.stance_knee_damping_nms_per_deg >= 0.0
                and math.isfinite(self.stance_knee_rest_deg) and -10.0 <= self.stance_knee_rest_deg <= 60.0):
            raise ModelInputError("stance_knee_stiffness_nm_per_deg, stance_knee_damping_nms_per_deg: expected non-negative "
                                  "numbers; stance_knee_rest_deg: expected -10..60 deg")
        if not (math.isfinite(self.heel_rocker_ratio) and 0.0 <= self.heel_rocker_ratio <= 20.0):
            raise ModelInputError(f"heel_rocker_ratio={self.heel_rocker_ratio}: expected 0 (off) .. 20")
        if self.heel_off_ankle_deg is not None and not (
                math.isfinite(self.heel_off_ankle_deg) and -20.0 <= self.heel_off_ankle_deg <= 40.0
                and math.isfinite(self.heel_off_ratio) and 0.0 <= self.heel_off_ratio <= 10.0
                and math.isfinite(self.heel_off_ramp_deg) and 0.1 <= self.heel_off_ramp_deg <= 45.0):
            raise ModelInputError("heel_off_ankle_deg (-20..40 deg or None), heel_off_ratio (0..10), heel_off_ramp_deg "
                                  "(0.1..45 deg): out of range")
        if self.size_reference is not None:
            ref = tuple(self.size_reference)
            if not (len(ref) == 3 and ref[0] in ("male", "female") and all(
                    isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in ref[1:])):
                raise ModelInputError(f"size_reference={self.size_reference!r}: expected None or (sex, stature_m, mass_kg)")
            object.__setattr__(self, "size_reference", (str(ref[0]), float(ref[1]), float(ref[2])))
        if not (math.isfinite(self.heel_strike_contact_s) and 0.0 <= self.heel_strike_contact_s <= 0.1):
            raise ModelInputError(f"heel_strike_contact_s={self.heel_strike_contact_s}: expected 0..0.1 s")
        if not (math.isfinite(self.swing_ankle_target_deg) and -30.0 <= self.swing_ankle_target_deg <= 30.0):
            raise ModelInputError(f"swing_ankle_target_deg={self.swing_ankle_target_deg}: expected a finite angle "
                                  "within ±30° (dorsiflexion +)")

    @classmethod
    def paper(cls) -> "MuscleParams":
        """Table 1 exactly: k_i12 = k_i22 = 20, k_i13 = 20, k_i23 = 8 Nm/deg, r_i32 = 1.5 Nm/kg, rest 0."""
        return cls(
            stiffness_nm_per_deg=_symmetric({(1, 2): 20.0, (2, 2): 20.0, (1, 3): 20.0, (2, 3): 8.0}),
            rest_deg=_symmetric({(1, 2): 0.0, (2, 2): 0.0, (1, 3): 0.0, (2, 3): 0.0}),
            push_off_nm_per_kg={"1": 1.5, "2": 1.5},
            push_off_knee_fraction=0.0,
            push_off_end_deg=None,
            swing_knee_stop="lock",
            damping_nms_per_deg={},
            swing_ankle_hz=2.5,
            swing_ankle_target_deg=0.0,
            heel_strike_contact_s=0.0,
            swing_ankle_early_return=False,
            heel_rocker_ratio=0.0,
            swing_knee_brake_deg=0.0,
            swing_knee_brake_nm_per_deg=0.0,
            swing_knee_brake_nms_per_deg=0.0,
            stance_knee_yield=False,
            heel_off_ankle_deg=None,
            landing_knee_impulse_nms=None,
            size_reference=None,
        )

    # -- queries used by the phase equations -------------------------------------------------
    def k(self, side: int, joint: int, phase: int) -> float:
        """Total stiffness k_ijp + device, in Nm/rad (the integrators work in radians)."""
        key = _key(side, joint, phase)
        k = self.stiffness_nm_per_deg.get(key, 0.0) + self.assist_nm_per_deg.get(key, 0.0)
        return float(k) * 180.0 / math.pi

    def rest_rad(self, side: int, joint: int, phase: int) -> float:
        return math.radians(float(self.rest_deg.get(_key(side, joint, phase), 0.0)))

    def damping(self, side: int, joint: int) -> float:
        """Viscous damping in Nm·s/rad."""
        return float(self.damping_nms_per_deg.get(f"{side}{joint}", 0.0)) * 180.0 / math.pi

    def push_off_nm(self, side: int, mass_kg: float) -> float:
        """T_i32 = r_i32·M0 (Eq. 4)."""
        return float(self.push_off_nm_per_kg.get(str(side), 0.0)) * mass_kg

    # -- overrides (pathology, devices: §3.3) ------------------------------------------------
    def with_stiffness(self, side: int, joint: int, phase: int, k_nm_per_deg: float, rest_deg: float | None = None) -> "MuscleParams":
        key = _key(side, joint, phase)
        k = {**self.stiffness_nm_per_deg, key: float(k_nm_per_deg)}
        rest = dict(self.rest_deg) if rest_deg is None else {**self.rest_deg, key: float(rest_deg)}
        return replace(self, stiffness_nm_per_deg=k, rest_deg=rest)

    def with_assist(self, side: int, joint: int, phase: int, k_nm_per_deg: float) -> "MuscleParams":
        key = _key(side, joint, phase)
        return replace(self, assist_nm_per_deg={**self.assist_nm_per_deg, key: float(k_nm_per_deg)})

    def to_dict(self) -> dict:
        return asdict(self)


# The default ("walking") set, docs/equations.md §7: the push-off, double-stance springs, swing
# springs, damping, swing-ankle target and heel-rocker ratio calibrated jointly by
# `benchmarks/calibrate_gait.py` against Winter's curves on the PERIODIC cycle (the fixed point of
# the stride map, `WALKING_IC_DEG`), keeping issue 9's targets (each double stance 8–15 % of the
# cycle, trailing knee 30–45° and ankle −5° to −20° at toe-off, ...) and the periodic gaits of the
# 1.62 m 60 kg female and of 1.0 and 1.3 m/s; the swing knee carries no spring (k = 0), only damping.
DEFAULT_STIFFNESS = _symmetric({(1, 2): 1.0001, (2, 2): 1.9719, (1, 3): 3.4436, (2, 3): 0.0})
DEFAULT_REST = _symmetric({(1, 2): -12.202, (2, 2): 25.3201, (1, 3): 28.8225, (2, 3): 0.0})
# The terminal-swing knee brake (deg, Nm/deg, Nm·s/deg): available, off in the calibrated set (the
# knee lock and the damping already slow the shank: 25 ms before heel strike at 0.12 of its swing
# peak; benchmarks/calibrate_gait.py starts from the brake off, where its k and d have no effect).
DEFAULT_KNEE_BRAKE = (0.0, 0.0, 0.0)
# Viscous joint damping (§3.2's viscoelasticity), Nm·s/deg per "ij".
DEFAULT_DAMPING = {"11": 0.2633, "21": 0.2633, "12": 0.0354, "22": 0.0354}
# The default set's periodic gait for the male 1.70 m 88 kg (`model.find_periodic_gait`; E ≈ 1e-10):
# θ11, θ21, θ22 (deg), θ̇11, θ̇21, θ̇22 (deg/s) at right toe-off (docs/validation.md "Periodic
# gait"). Inside Table 1's grid; θ21 lies outside Table 1's narrower "Valid Range" column (−10…−5°).
WALKING_IC_DEG = (19.189846, -12.697684, 44.246102, -59.935953, 146.141431, 186.272516)
# With the yielding stance knee: the front (left) knee θ12 (deg), θ̇12 (deg/s) at right toe-off of the
# walking cycle (`InitialConditions(*WALKING_IC_DEG, *WALKING_KNEE_IC_DEG)`; Eq. 12's straight knee is 0, 0).
WALKING_KNEE_IC_DEG = (5.019074, 84.209508)


def _walking_ic():
    from .state import InitialConditions
    return InitialConditions(*WALKING_IC_DEG, *WALKING_KNEE_IC_DEG)


# The walking default cycle's initial conditions, all eight (the six of WALKING_IC_DEG and the
# front knee's θ12, θ̇12): what every caller that simulates "the default cycle" uses.
WALKING_IC = _walking_ic()
