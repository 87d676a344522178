"""Shared fixtures of the gearbox tests: the conservative model and a constant mesh stiffness."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgs_gearbox.geometry import GearPairParams
from mgs_gearbox.mesh_table import mesh_table
from mgs_gearbox.params import DrivetrainParams

R = dataclasses.replace


def _constant_table(k_value=None):
    """mesh_table_fn: the real shares with k held at its mean (or ``k_value``) [N/m]."""
    mt = mesh_table(GearPairParams())
    k = np.full(mt.n_per_rev, float(np.mean(mt.k)) if k_value is None else k_value)
    return lambda depth: (k, mt.share)


def _no_damping(p: DrivetrainParams, *, eccentricity: bool = True, **kw) -> DrivetrainParams:
    """Damping, friction and excitation (STE) off: the conservative model; with
    ``eccentricity=False`` also the motor's, pinion's and gear's eccentricities (the
    modal model: gravity and Harsha bearings stay on).  ``kw``: other fields replaced."""
    q = R(p,
          motor=R(p.motor, B=0.0, c1=0.0, c2=0.0, c3=0.0),
          input_coupling=R(p.input_coupling, c=0.0),
          output_coupling=R(p.output_coupling, c=0.0),
          input_shaft=R(p.input_shaft, c=0.0), output_shaft=R(p.output_shaft, c=0.0),
          bearing1=R(p.bearing1, c=0.0), bearing2=R(p.bearing2, c=0.0),
          bearing3=R(p.bearing3, c=0.0), bearing4=R(p.bearing4, c=0.0),
          mesh=R(p.mesh, damping_ratio=0.0, friction_law="none", ste_amplitude=0.0),
          **kw)
    if not eccentricity:
        q = R(q, motor=R(q.motor, eccentricity=0.0), pinion=R(q.pinion, eccentricity=0.0),
              gear=R(q.gear, eccentricity=0.0))
    return q


@pytest.fixture(scope="session")
def no_damping():
    """``no_damping(p, eccentricity=True, **kw) -> DrivetrainParams`` (:func:`_no_damping`)."""
    return _no_damping


@pytest.fixture(scope="session")
def constant_table():
    """``constant_table(k_value=None)``: a mesh_table_fn of constant stiffness (:func:`_constant_table`)."""
    return _constant_table
