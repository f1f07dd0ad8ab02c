"""Mesh stiffness from tooth geometry (model/geometry) as a stiffness model of the core."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.model.geometry import Rack, SpurGear, gear_mesh_stiffness, rack_mesh_stiffness

if TYPE_CHECKING:
    from antibacklash_ros.config.schema import Config, PinionConfig, RackConfig
    from antibacklash_ros.model.geometry import MeshStiffnessCycle


def spur_gear(pinion: PinionConfig) -> SpurGear:
    """The pinion of a configuration as geometry input."""
    return SpurGear(
        teeth=pinion.teeth, module=pinion.module, pressure_angle=pinion.pressure_angle,
        face_width=pinion.face_width, addendum_coefficient=pinion.addendum_coefficient,
        dedendum_coefficient=pinion.dedendum_coefficient,
        root_fillet_coefficient=pinion.root_fillet_coefficient, profile_shift=pinion.profile_shift,
        bore_diameter=pinion.bore_diameter, youngs_modulus=pinion.youngs_modulus,
        poisson_ratio=pinion.poisson_ratio,
    )


def rack_geometry(pinion: PinionConfig, rack: RackConfig) -> Rack:
    """The rack of a configuration as geometry input (module and pressure angle of the pinion)."""
    return Rack(
        module=pinion.module, pressure_angle=pinion.pressure_angle, face_width=rack.face_width,
        height=rack.height, addendum_coefficient=rack.addendum_coefficient,
        dedendum_coefficient=rack.dedendum_coefficient, youngs_modulus=rack.youngs_modulus,
        poisson_ratio=rack.poisson_ratio,
    )


def mesh_cycles(config: Config) -> tuple[MeshStiffnessCycle, MeshStiffnessCycle]:
    """Pinion-pinion and rack-pinion stiffness over a mesh cycle from the gear data."""
    gear = spur_gear(config.pinion)
    ratios = [getattr(config.stiffness, kind).geometry_contact_ratio or None
              for kind in ('pinion_pinion', 'rack_pinion')]
    pp = gear_mesh_stiffness(gear, gear, n_samples=720, contact_ratio=ratios[0])
    rp = rack_mesh_stiffness(gear, rack_geometry(config.pinion, config.rack), n_samples=720,
                             contact_ratio=ratios[1])
    return pp, rp


@dataclass(frozen=True)
class GeometryStiffness:
    """A mesh stiffness cycle computed from geometry, resampled on request.

    Attributes:
        cycle: The geometry result.
        smoothing: Moving-average width of the contact switches, fraction of a cycle.
    """

    cycle: MeshStiffnessCycle
    smoothing: float

    def sample(self, n: int) -> np.ndarray:
        """Return the stiffness at ``u_j = j / n`` [N/m]."""
        return np.asarray(self.cycle.sample_uniform(n, smoothing_width=self.smoothing), dtype=float)


def geometry_stiffness(config: Config, rack: bool, smoothing: float) -> GeometryStiffness:
    """The geometry stiffness model of the rack-pinion (``rack``) or pinion-pinion meshes."""
    return GeometryStiffness(mesh_cycles(config)[int(rack)], smoothing)
