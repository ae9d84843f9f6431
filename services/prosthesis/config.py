"""The prosthesis service's settings, and the bench-like plant's parameters (docs/algorithms.md).

Every difficulty of the paper's bench is its own seeded model with its parameters here, so that a
calibration can say which number moved which figure. Setting a model's size to 0 turns it off
(`PlantConfig.ideal()` is the old, easy plant).
"""

from __future__ import annotations

import msgspec

from common.service import ServiceConfig

PREDICTORS = ("full", "sensor", "paper")  # LIA + MPC's models of its hand (FingerParams.for_plant)


class _Params(msgspec.Struct, kw_only=True, frozen=True, forbid_unknown_fields=True):
    pass


class FilmSensorConfig(_Params):
    """Thin-film (force-sensing resistor) pressure sensors, one per phalanx."""

    threshold_n: float = 0.35  # below this the film reads nothing: first contact already moved the object
    full_scale_n: float = 19.6  # 2 kg
    bits: int = 8  # ADC over the full scale: ~0.077 N steps
    knee_n: float = 0.6  # low sensitivity at light load: reads F·(1 − e^(−F/knee))
    sensitivity_spread: float = 0.1  # each sensor's gain drawn in 1 ± this (unknown to the controller)
    noise_n: float = 0.03  # white noise floor under load
    noise_rel: float = 0.02  # and its part proportional to the reading
    hysteresis_n: float = 0.1  # dead band of the film's play: unloading reads higher than loading
    hysteresis_rel: float = 0.1  # its part proportional to load (FSRs: ~10 %)
    rate_hz: float = 25.0  # the sensors' multiplexed ADC sample rate: the controller sees the last sample
    delay_samples: int = 1  # a sample reaches the controller this many samples after it was taken


class ContactConfig(_Params):
    """Viscoelastic contact: the object's curve with a Hunt–Crossley term and relaxation."""

    stiffness_spread: float = 0.3  # per trial, the object's stiffness is scaled by U(1 ± this)
    damping_scale: float = 1.0  # times each object's Hunt–Crossley damping (s/mm)


class ObjectMotionConfig(_Params):
    """The object is held by the fingers only: it shifts in the hand."""

    contact_offset_mm: float = (
        1.2  # each finger's surface patch is offset by N(0, this): contact times differ
    )
    hold_n_mm: float = 1.5  # the grip's restoring stiffness against a finger pressing harder than the mean
    mass_kg: float = 0.05  # the object's inertia against that shift
    damping_ratio: float = 0.25
    wander_mm: float = 0.5  # RMS of the object's slow seeded drift in the hand, per finger
    wander_s: float = 0.8  # its correlation time


class BounceConfig(_Params):
    """The rigid–flexible finger's own flex and inertia: a stiff object makes it bounce on impact."""

    flex_n_mm: float = 6.0  # stiffness of the finger structure between linkage and pad
    mass_kg: float = 0.015  # finger + reflected rod inertia at the contact
    damping_ratio: float = 0.08


class CylinderDriveConfig(_Params):
    """The micro electric cylinder's lead screw and linkage: friction and backlash."""

    stiction_mm: float = 0.1  # from rest the servo only breaks away past this position error
    stiction_mm_per_n: float = 0.03  # and the lead screw's friction grows with the finger's load
    backlash_mm: float = 0.12  # play between rod and finger linkage (the encoder reads the rod)


class PlantConfig(_Params):
    sensor: FilmSensorConfig = FilmSensorConfig()
    contact: ContactConfig = ContactConfig()
    motion: ObjectMotionConfig = ObjectMotionConfig()
    bounce: BounceConfig = BounceConfig()
    drive: CylinderDriveConfig = CylinderDriveConfig()

    def without(self, *models: str) -> PlantConfig:
        """This plant with the named models (sensor, contact, motion, bounce, drive) made ideal."""
        ideal = PlantConfig.ideal()
        unknown = set(models) - set(self.__struct_fields__)
        if unknown:
            raise ValueError(
                f"unknown plant models {sorted(unknown)}; expected some of {self.__struct_fields__}"
            )
        return msgspec.structs.replace(self, **{m: getattr(ideal, m) for m in models})

    @classmethod
    def ideal(cls) -> PlantConfig:
        """No bench difficulty: exact, fast sensors, known stiffness, a still object, no play."""
        return cls(
            sensor=FilmSensorConfig(threshold_n=0.049, bits=10, knee_n=0.25, sensitivity_spread=0.0,
                                    noise_n=0.01, noise_rel=0.01, hysteresis_n=0.0, hysteresis_rel=0.0,
                                    rate_hz=1000.0, delay_samples=0),
            contact=ContactConfig(stiffness_spread=0.0),
            motion=ObjectMotionConfig(contact_offset_mm=0.0, wander_mm=0.0, hold_n_mm=0.0),
            bounce=BounceConfig(flex_n_mm=0.0),
            drive=CylinderDriveConfig(stiction_mm=0.0, stiction_mm_per_n=0.0, backlash_mm=0.0),
        )  # fmt: skip


class ProsthesisConfig(ServiceConfig):
    rate_hz: float = 100.0  # force control period 10 ms (Wu & Wu)
    mode: str = "mpc"  # mpc | admittance | pid; switch at run time with ctl/prosthesis/mode
    mpc_solver: str = "exact"  # exact (DAQP, active-set) | osqp (ADMM, the solver until 2026-12-22)
    object: str = "sponge"  # sponge | cotton_doll | silica_gel_column | empty_bottle
    max_intent_age_ms: float = 150.0  # older intent: hold the current grip
    k_p: float = 1.0  # grasp force = k_p · intent force, shared by the grasp's fingers
    hand_limit_n: float = 10.0  # per finger, whatever the object
    target_rate_n_s: float = 10.0  # how fast a finger's target may change: a jump in intent must not crush
    # while a grasp is intended, each of its fingers asks for at least this (N): the hand stays on
    # the object when the estimate falls to 0 between squeezes, instead of opening and approaching
    # again at 4 mm/s (1-1.5 s late at every squeeze of the live chain, deploy/chain_myo.toml); 0: off
    contact_hold_n: float = 0.0
    seed: int = 0
    plant: PlantConfig = PlantConfig()  # the simulated hand's bench difficulties
