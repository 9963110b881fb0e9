"""Drones for the descent, critical-area and SORA models: [`Drone`][bvlos.config.drones.Drone] and
[`DRONE_PRESETS`][bvlos.config.drones.DRONE_PRESETS].

They are configuration (the area file's ``[drone]`` names a preset and overrides its fields), so they live in
[`bvlos.config.drones`][bvlos.config.drones]; this module keeps the model's import path.
"""

from __future__ import annotations

from bvlos.config.drones import DRONE_PRESETS, GLIDE_SPEED_FRACTION, PERSON_RADIUS_M, Drone, DroneKind

__all__ = ["DRONE_PRESETS", "GLIDE_SPEED_FRACTION", "PERSON_RADIUS_M", "Drone", "DroneKind"]
