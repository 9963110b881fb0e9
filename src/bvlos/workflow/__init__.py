"""Orchestration: read an area's sources, build its layers, plan, fly and verify its missions (``plan_area``,
``build_area_layers``), with the stage cache, batches, the estimate and its guard."""
